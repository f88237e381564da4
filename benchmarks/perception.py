"""Per-frame perception cost: backbone, region proposals and object featurising.

    python benchmarks/perception.py --json [--reps 20] [--proposal_net PATH] [--clock wall]

On a 320x240 frame (``skimage.data.coffee`` resized; random noise if
scikit-image is missing) with 30 fixed random boxes (sides 16-100 px) it
prints, for each variant (the stride-16 network ``eager`` or ``fast``: in
bf16 with channels-last perception/bf16_stride16.py from the uint8 frame,
the same bits as eager, in bf16 without channels-last the plain network
traced, in fp32 BatchNorm folded, traced and frozen
(perception/fused_backbone.py); torch threads 1 / 2, ``inference_mode`` vs
``no_grad``, channels_last, bf16 autocast, input scale). The first row is
what ``Perception`` runs by default (fast, bf16, channels-last, 1 thread);
the second the eager fp32 network (this benchmark's first row before the
fast paths), the third the fast fp32 path:

* ``backbone_s16_ms`` -- stem + blocks up to the stride-16 stage (what the
  region proposer needs); ``backbone_full_ms`` -- the whole net incl. head;
  ``backbone_s16_to_32_ms`` -- resuming from the stride-16 map to stride 32;
* ``propose_ms`` -- ``RegionProposalNet.propose`` on the stride-16 map
  (head from ``--proposal_net`` or, if none, a randomly initialised head:
  same cost, meaningless boxes; ``null`` if the module is missing);
* ``shared_ms`` -- shared-mode featurising of the 30 boxes reusing the
  proposer's maps (``feature_maps=``), ``shared_own_pass_ms`` -- shared mode
  running its own backbone pass, ``crop_ms`` -- crop mode;
* ``crop_over_shared`` (= crop_ms / shared_own_pass_ms; ``..._reused`` uses
  shared_ms), ``cos_crop_shared`` -- mean over boxes of cos(f_crop, f_shared);
* ``total_ms`` = backbone_s16 + propose + shared (+ resume to 32 when the
  default stage needs it); goal <= 12 ms.

Then ``bf16_paths_ms``: the stride-16 map by the eager bf16 network, the
bf16 trace (the default before), Bf16Stride16 with plain and with
oneDNN-reordered weights (the default), taking turns call by call, each
with whether its map is the eager map bit for bit. And ``hypotheses_ms``:
``Perception.backbone_maps`` and
``Perception.hypotheses`` of the frame (backbone, the shipped proposer with
its NMS and part rule, f(o): what a camera tick of the closed loop costs)
for the default, eager bf16, fast fp32 and eager fp32 configurations,
taking turns call by call; for the default also its NMS with box voting on
the frame's candidate boxes (``nms_with_voting_ms``).

Like a ``Perception``, the benchmark first keeps freed memory in the
process (perception/freed_memory.py; ``--malloc_default`` leaves glibc's
malloc as it is for the rows and ``bf16_paths_ms``, to measure that lever;
``hypotheses_ms`` builds Perceptions, which set it).

Timings are medians over ``--reps`` repetitions after warm-up, in CPU time
of this process (``time.process_time``; ``--clock wall`` for wall time):
the machine is shared, and CPU time moves less with its load (the load
average is recorded). With 2 threads CPU time counts both.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from drake_objattn.provenance import script_made_by  # noqa: E402

WIDTH, HEIGHT, NUM_BOXES = 320, 240, 30


def frame_and_boxes(seed: int = 0):
    import cv2

    try:
        from skimage import data
        rgb = cv2.resize(data.coffee(), (WIDTH, HEIGHT), interpolation=cv2.INTER_AREA)
        source = "skimage.data.coffee"
    except ImportError:
        rgb = np.random.default_rng(seed).integers(0, 256, (HEIGHT, WIDTH, 3), np.uint8)
        source = "noise"
    rng = np.random.default_rng(seed)
    wh = rng.uniform(16, 100, (NUM_BOXES, 2))
    xy = rng.uniform(0, 1, (NUM_BOXES, 2)) * ([WIDTH, HEIGHT] - wh)
    boxes = np.concatenate([xy, xy + wh], axis=1).astype(np.float32)
    return rgb, boxes, source


CLOCK = {"cpu": time.process_time, "wall": time.perf_counter}
_clock = [time.process_time]


def median_ms(fn, reps: int, warmup: int = 3) -> float:
    clock = _clock[0]
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(reps):
        t = clock()
        fn()
        times.append(clock() - t)
    return round(1e3 * float(np.median(times)), 2)


def load_proposer(path):
    try:
        from drake_objattn.perception import proposal_net as pn
    except ImportError as exc:
        return None, f"drake_objattn.perception.proposal_net not importable: {exc}"
    if path is not None:
        return pn.load_proposal_net(path), f"trained head {path}"
    import torch
    return pn.RegionProposalNet(generator=torch.Generator().manual_seed(0)), \
        "randomly initialised head (timing only)"


def run_variant(model, rgb, boxes, net, *, backbone, threads, grad_mode, channels_last, bf16,
                input_scale, stages, reps):
    import cv2
    import torch

    from drake_objattn.perception.backbone import preprocess_rgb
    from drake_objattn.perception.backbone_stages import feature_stages
    from drake_objattn.perception.bf16_stride16 import Bf16Stride16
    from drake_objattn.perception.featurizer import FeatureExtractor
    from drake_objattn.perception.featurizer_config import FeaturizerConfig
    from drake_objattn.perception.fused_backbone import frozen_stride16, traced_stride16

    torch.set_num_threads(threads)
    model = model.to(memory_format=torch.channels_last if channels_last
                     else torch.contiguous_format)
    img = rgb
    if input_scale != 1.0:
        size = (int(round(WIDTH * input_scale)), int(round(HEIGHT * input_scale)))
        img = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA if input_scale < 1
                         else cv2.INTER_LINEAR)
    x = preprocess_rgb(img)
    if channels_last:
        x = x.contiguous(memory_format=torch.channels_last)

    def ctx():
        stack = contextlib.ExitStack()
        stack.enter_context(torch.inference_mode() if grad_mode == "inference_mode"
                            else torch.no_grad())
        if bf16:
            stack.enter_context(torch.autocast("cpu", dtype=torch.bfloat16))
        return stack

    fast = fast_bf16 = None
    if backbone == "fast":
        hw = tuple(x.shape[2:])
        if bf16 and channels_last:  # what Perception runs, from the uint8 frame
            fast_bf16 = Bf16Stride16(model, hw)
        elif bf16:
            fast = traced_stride16(model, hw, channels_last=False)
        else:
            fast = frozen_stride16(model, hw, channels_last=channels_last)

    def s16():
        if fast_bf16 is not None:
            return fast_bf16(img)
        with ctx():
            if fast is not None:
                return fast(x)
            return feature_stages(model, x, stages=(16,))[16]

    def full():
        with ctx():
            return feature_stages(model, x)

    f16 = s16().float()

    def s16_to_32():
        with ctx():
            return feature_stages(model, f16, stages=(32,), from_stage=16)

    row = {"backbone": backbone, "threads": threads, "grad_mode": grad_mode, "channels_last": channels_last,
           "bf16": bf16, "input_scale": input_scale,
           "input_hw": [int(x.shape[2]), int(x.shape[3])],
           "stages": "+".join(str(k) for k in stages)}
    row["backbone_s16_ms"] = median_ms(s16, reps)
    row["backbone_full_ms"] = median_ms(full, reps)
    row["backbone_s16_to_32_ms"] = median_ms(s16_to_32, reps)
    if net is not None:
        size = (int(x.shape[3]), int(x.shape[2]))
        row["propose_ms"] = median_ms(lambda: net.propose(f16, size), reps)
    else:
        row["propose_ms"] = None

    kw = dict(stages=stages, channels_last=channels_last, bf16=bf16)
    shared_own = FeatureExtractor(model, FeaturizerConfig(mode="shared", input_scale=input_scale,
                                                          **kw))
    crop = FeatureExtractor(model, FeaturizerConfig(mode="crop", **kw))
    # The proposer's maps: the stride-16 map of this frame (at full scale only).
    if input_scale == 1.0:
        given = {16: f16}
        row["shared_ms"] = median_ms(lambda: shared_own.features(rgb, boxes, feature_maps=given),
                                     reps)
    else:
        given = None
        row["shared_ms"] = None
    row["shared_own_pass_ms"] = median_ms(lambda: shared_own.features(rgb, boxes), reps)
    row["crop_ms"] = median_ms(lambda: crop.features(rgb, boxes), max(3, reps // 4), warmup=1)
    f_shared = shared_own.features(rgb, boxes)
    f_crop = crop.features(rgb, boxes)
    if given is not None:
        f_given = shared_own.features(rgb, boxes, feature_maps=given)
        row["max_abs_diff_given_vs_own"] = float(np.abs(f_given - f_shared).max())
    row["crop_over_shared"] = round(row["crop_ms"] / row["shared_own_pass_ms"], 2)
    row["crop_over_shared_reused"] = (round(row["crop_ms"] / row["shared_ms"], 1)
                                      if row["shared_ms"] else None)
    row["cos_crop_shared"] = round(float(np.mean(np.sum(f_crop * f_shared, axis=1))), 4)
    shared_part = row["shared_ms"] if row["shared_ms"] is not None else (
        row["shared_own_pass_ms"] - row["backbone_s16_ms"])
    row["total_ms"] = round(row["backbone_s16_ms"] + (row["propose_ms"] or 0.0) + shared_part, 2)
    model.to(memory_format=torch.contiguous_format)
    return row


def hypotheses_ms(rgb, reps: int) -> dict:
    """CPU ms of Perception.backbone_maps(rgb) and Perception.hypotheses(rgb)
    (the shipped proposer with its NMS and part rule, f(o)) per
    configuration, the configurations taking turns call by call (so a
    change of the machine's load falls on all of them alike)."""
    import dataclasses

    from drake_objattn.perception.loaded_models import Perception, PerceptionConfig

    default = PerceptionConfig()
    configs = {"default (fast bf16)": default,
               "eager bf16": dataclasses.replace(default, fast_stride16=False),
               "fast fp32": dataclasses.replace(default, bf16=False),
               "eager fp32": dataclasses.replace(default, fast_stride16=False, bf16=False)}
    perceptions = {name: Perception(config) for name, config in configs.items()}
    clock = _clock[0]
    times = {name: {"backbone": [], "hypotheses": []} for name in configs}
    for _ in range(3):  # warm-up (the traces are made on the first call)
        for p in perceptions.values():
            p.hypotheses(rgb)
    for _ in range(reps):
        for name, p in perceptions.items():
            t = clock()
            p.backbone_maps(rgb)
            times[name]["backbone"].append(clock() - t)
            t = clock()
            p.hypotheses(rgb)
            times[name]["hypotheses"].append(clock() - t)
    result = {name: {"backbone_ms": round(1e3 * float(np.median(t["backbone"])), 2),
                     "hypotheses_ms": round(1e3 * float(np.median(t["hypotheses"])), 2),
                     "boxes": int(len(perceptions[name].hypotheses(rgb).boxes))}
              for name, t in times.items()}
    result["default (fast bf16)"].update(nms_with_voting(perceptions["default (fast bf16)"], rgb,
                                                         reps))
    return result


def nms_with_voting(perception, rgb, reps: int) -> dict:
    """CPU ms of the default perception's NMS with box voting on the frame's
    candidate boxes (the proposal head's, before NMS), and their count."""
    from drake_objattn.perception.proposal_filters import nms_with_voting as nms_voting

    maps = perception.backbone_maps(rgb)
    boxes, scores = perception.proposal_net.propose(maps[16], (rgb.shape[1], rgb.shape[0]))
    ms = median_ms(lambda: nms_voting(boxes, scores, iou=perception.config.nms_iou,
                                      top_n=perception.config.top_n), reps)
    return {"candidates": int(len(boxes)), "nms_with_voting_ms": ms}



def bf16_paths_ms(model, rgb, reps: int) -> dict:
    """CPU ms of the stride-16 map of the frame by the bf16 paths, taking
    turns call by call, each from the uint8 frame: the eager network under
    autocast, the plain network traced under autocast (the default before
    Bf16Stride16), Bf16Stride16 without and with oneDNN's reordered weights
    (the default); and whether each map is the eager map bit for bit."""
    import torch

    from drake_objattn.perception.backbone import preprocess_rgb
    from drake_objattn.perception.backbone_stages import stride16_features
    from drake_objattn.perception.bf16_stride16 import Bf16Stride16
    from drake_objattn.perception.fused_backbone import traced_stride16

    torch.set_num_threads(1)
    model = model.to(memory_format=torch.channels_last)
    hw = rgb.shape[:2]
    traced = traced_stride16(model, hw)
    unpacked, packed = Bf16Stride16(model, hw, packed=False), Bf16Stride16(model, hw)

    def channels_last(frame):
        return preprocess_rgb(frame).contiguous(memory_format=torch.channels_last)

    def eager(frame):
        with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16):
            return stride16_features(model, channels_last(frame)).float()

    def run_traced(frame):
        with torch.inference_mode():
            return traced(channels_last(frame))

    paths = {"eager bf16": eager, "traced bf16 (before)": run_traced,
             "Bf16Stride16, plain weights": unpacked, "Bf16Stride16 (default)": packed}
    reference = eager(rgb)
    clock = _clock[0]
    times = {name: [] for name in paths}
    for _ in range(3):
        for path in paths.values():
            path(rgb)
    for _ in range(reps):
        for name, path in paths.items():
            t = clock()
            path(rgb)
            times[name].append(clock() - t)
    model.to(memory_format=torch.contiguous_format)
    return {name: {"ms": round(1e3 * float(np.median(times[name])), 2),
                   "eager_bits": bool(torch.equal(path(rgb).view(torch.int32),
                                                  reference.view(torch.int32)))}
            for name, path in paths.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print JSON only")
    parser.add_argument("--reps", type=int, default=20)
    parser.add_argument("--proposal_net", type=Path, default=None)
    parser.add_argument("--quick", action="store_true", help="only the default variant")
    parser.add_argument("--clock", choices=sorted(CLOCK), default="cpu",
                        help="cpu: time.process_time (default); wall: time.perf_counter")
    parser.add_argument("--malloc_default", action="store_true",
                        help="leave glibc's malloc thresholds alone (Perception raises them: "
                             "perception/freed_memory.py), to measure what that saves")
    args = parser.parse_args()
    _clock[0] = CLOCK[args.clock]
    load_before = [round(v, 2) for v in os.getloadavg()]
    if not args.malloc_default:  # as a Perception does when it is built
        from drake_objattn.perception.freed_memory import keep_freed_memory
        freed_memory_kept = keep_freed_memory()
    else:
        freed_memory_kept = False

    import torch

    from drake_objattn.perception.backbone import load_efficientnet_lite0
    from drake_objattn.perception.featurizer_config import FeaturizerConfig

    log = (lambda *a: print(*a, file=sys.stderr)) if args.json else print
    model = load_efficientnet_lite0()
    rgb, boxes, source = frame_and_boxes()
    net, net_info = load_proposer(args.proposal_net)
    default_stages = FeaturizerConfig().stages
    base = dict(backbone="eager", threads=1, grad_mode="inference_mode", channels_last=False,
                bf16=False, input_scale=1.0, stages=default_stages)
    default = {**base, "backbone": "fast", "channels_last": True, "bf16": True}
    fast32 = {**base, "backbone": "fast", "channels_last": True}
    variants = [default, base, fast32]
    if not args.quick:
        variants += [
            {**default, "threads": 2},
            {**fast32, "threads": 2},
            {**fast32, "channels_last": False},
            {**base, "threads": 2},
            {**base, "grad_mode": "no_grad"},
            {**base, "channels_last": True},
            {**base, "channels_last": True, "threads": 2},
            {**base, "bf16": True},
            {**base, "bf16": True, "channels_last": True},
            {**base, "input_scale": 0.75},
            {**base, "input_scale": 0.5},
            {**base, "input_scale": 0.75, "channels_last": True},
            {**base, "stages": (32,)},
            {**base, "stages": ("head",)},
        ]
    rows = []
    for v in variants:
        row = run_variant(model, rgb, boxes, net, reps=args.reps, **v)
        rows.append(row)
        log(json.dumps(row))
    torch.set_num_threads(1)
    result = {"made_by": script_made_by(__file__, sys.argv[1:]), "benchmark": "perception", "image": f"{WIDTH}x{HEIGHT}",
              "frame": source,
              "num_boxes": NUM_BOXES, "proposer": net_info, "clock": args.clock,
              "default_stages": "+".join(str(k) for k in default_stages),
              "goal_total_ms": 12.0, "goal_crop_over_shared": 5.0, "rows": rows,
              "keep_freed_memory": freed_memory_kept,
              "bf16_paths_ms": bf16_paths_ms(model, rgb, args.reps),
              "hypotheses_ms": hypotheses_ms(rgb, args.reps),
              "loadavg_before": load_before,
              "loadavg_after": [round(v, 2) for v in os.getloadavg()]}
    print(json.dumps(result, indent=None if args.json else 1))


if __name__ == "__main__":
    main()
