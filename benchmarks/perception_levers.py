"""The small measurements behind perception/bf16_stride16.py and
perception/freed_memory.py (docs/speed.md).

    python benchmarks/perception_levers.py --json [--reps 100]

* ``relu6_us`` -- ReLU6 of a 1x96x120x160 bf16 channels-last map (the
  largest of the stride-16 network at 320x240): torch's clamp against
  ``relu6_bits`` (the int16 clamp of its bits) in place, and whether they
  give the same bits;
* ``batch_norm_us`` -- BatchNorm of that map (float32 statistics) by
  ``F.batch_norm`` against ``native_batch_norm.out`` into its input;
* ``fixed_ms`` -- Bf16Stride16 on a 16x16 frame, where the arithmetic is
  nothing: what a call costs besides it, with oneDNN-reordered and with
  plain weights;
* ``page_faults`` -- minor page faults and system CPU ms per
  ``Perception.hypotheses`` of the benchmark frame, in fresh processes
  with glibc's malloc as it is and with ``keep_freed_memory`` (a Perception
  sets it when built; the child undoes that by replacing the function
  before building it), ``--processes`` of each, taking turns.

Medians of CPU time (``time.process_time``) over ``--reps`` calls; the
load average is recorded.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from drake_objattn.provenance import script_made_by  # noqa: E402


def median_us(fn, reps: int) -> float:
    for _ in range(5):
        fn()
    times = []
    for _ in range(reps):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return round(1e6 * float(np.median(times)), 1)


def relu6_and_batch_norm(reps: int) -> tuple[dict, dict]:
    import torch
    import torch.nn.functional as F

    from drake_objattn.perception.bf16_stride16 import relu6_bits

    g = torch.Generator().manual_seed(0)
    x = (3 * torch.randn(1, 96, 120, 160, generator=g)).to(torch.bfloat16).contiguous(
        memory_format=torch.channels_last)
    same = torch.equal(relu6_bits(x.clone()).view(torch.int16),
                       torch.clamp(x, 0, 6).view(torch.int16))
    scratch = x.clone()
    relu6 = {"torch_clamp": median_us(lambda: torch.clamp(x, 0, 6), reps),
             "relu6_bits_in_place": median_us(lambda: relu6_bits(scratch), reps),
             "same_bits": bool(same)}
    mean, weight, bias = (torch.randn(96, generator=g) for _ in range(3))
    var = torch.rand(96, generator=g) + 0.1
    empty = torch.empty(0)
    want = F.batch_norm(x, mean, var, weight, bias, False, 0.0, 1e-3)
    inplace = x.clone()
    torch.ops.aten.native_batch_norm.out(inplace, weight, bias, mean, var, False, 0.0, 1e-3,
                                         out=inplace, save_mean=empty, save_invstd=empty)
    copies = iter([x.clone() for _ in range(reps + 5)])

    def in_place():
        y = next(copies)
        torch.ops.aten.native_batch_norm.out(y, weight, bias, mean, var, False, 0.0, 1e-3,
                                             out=y, save_mean=empty, save_invstd=empty)

    batch_norm = {"F_batch_norm": median_us(
                      lambda: F.batch_norm(x, mean, var, weight, bias, False, 0.0, 1e-3), reps),
                  "native_batch_norm_out_in_place": median_us(in_place, reps),
                  "same_bits": bool(torch.equal(inplace.view(torch.int16),
                                                want.view(torch.int16)))}
    return relu6, batch_norm


def fixed_ms(reps: int) -> dict:
    from drake_objattn.perception.backbone import load_efficientnet_lite0
    from drake_objattn.perception.bf16_stride16 import Bf16Stride16

    model = load_efficientnet_lite0()
    frame = np.zeros((16, 16, 3), np.uint8)
    out = {}
    for name, packed in (("reordered_weights", True), ("plain_weights", False)):
        network = Bf16Stride16(model, (16, 16), packed=packed)
        out[name] = round(median_us(lambda: network(frame), reps) / 1e3, 3)  # noqa: B023
    return out


def child_page_faults(keep: bool, frames: int) -> dict:
    """In this (fresh) process: faults and system ms per hypotheses frame."""
    import drake_objattn.perception.freed_memory as freed_memory

    if not keep:
        freed_memory.keep_freed_memory = lambda: False
    import torch
    from perception import frame_and_boxes

    from drake_objattn.perception.loaded_models import Perception

    torch.set_num_threads(1)
    perception = Perception()
    rgb, _, _ = frame_and_boxes()
    for _ in range(3):
        perception.hypotheses(rgb)
    before = resource.getrusage(resource.RUSAGE_SELF)
    for _ in range(frames):
        perception.hypotheses(rgb)
    after = resource.getrusage(resource.RUSAGE_SELF)
    return {"minor_faults": round((after.ru_minflt - before.ru_minflt) / frames, 1),
            "system_ms": round(1e3 * (after.ru_stime - before.ru_stime) / frames, 3)}


def page_faults(processes: int, frames: int) -> dict:
    runs = {"malloc_default": [], "keep_freed_memory": []}
    for _ in range(processes):
        for name in runs:
            out = subprocess.run(
                [sys.executable, __file__, "--_child", name, "--frames", str(frames)],
                check=True, capture_output=True, text=True).stdout
            runs[name].append(json.loads(out.strip().splitlines()[-1]))
    return runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print JSON only")
    parser.add_argument("--reps", type=int, default=100, help="calls per median")
    parser.add_argument("--processes", type=int, default=4,
                        help="fresh processes per malloc setting for page_faults")
    parser.add_argument("--frames", type=int, default=30,
                        help="hypotheses frames per process for page_faults")
    parser.add_argument("--_child", choices=["malloc_default", "keep_freed_memory"],
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.reps < 1 or args.processes < 1 or args.frames < 1:
        parser.error("--reps, --processes and --frames must be >= 1")
    if args._child:
        print(json.dumps(child_page_faults(args._child == "keep_freed_memory", args.frames)))
        return
    import torch

    torch.set_num_threads(1)
    load_before = [round(v, 2) for v in os.getloadavg()]
    relu6, batch_norm = relu6_and_batch_norm(args.reps)
    result = {"made_by": script_made_by(__file__, sys.argv[1:]),
              "benchmark": "perception_levers", "clock": "cpu",
              "relu6_us": relu6, "batch_norm_us": batch_norm,
              "fixed_ms": fixed_ms(args.reps),
              "page_faults": page_faults(args.processes, args.frames),
              "loadavg_before": load_before,
              "loadavg_after": [round(v, 2) for v in os.getloadavg()]}
    print(json.dumps(result, indent=None if args.json else 1))


if __name__ == "__main__":
    main()
