"""What the raw-pixel baseline's frozen conv layers see of each mug preset.

    python benchmarks/rawpixels_mugs.py --json [--positions 16] [--model models/perception/rawpixels_brown.pt]

For each mug preset at the evaluation's held-out positions
(conditions.heldout_positions, the same spots `objattn evaluate` uses), the
first frame of the pour (arm at its start pose) goes through the pretrained
conv layers: the error [mm] of the (x, y) they regress (they were trained on
the brown mug only), and how far the 64 feature points move from the brown
mug's at the same spot (RMS over the 64 numbers, in the [-1, 1] image
coordinates). A policy that sees these points can only pour into a mug whose
points land where the brown mug's would.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MUGS = "brown,pink,white,blue,black_and_white,tall_green,short_red"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario_file", type=Path, default=ROOT / "diagrams" / "pour.yaml")
    parser.add_argument("--model", type=Path,
                        default=ROOT / "models" / "perception" / "rawpixels_brown.pt")
    parser.add_argument("--positions", type=int, default=16)
    parser.add_argument("--mugs", default=MUGS)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    import torch

    from drake_objattn.perception.raw_pixels import load_rawpixels
    from drake_objattn.pretraining.mug_renderer import MugRenderer
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.pour.conditions import condition_scenario, heldout_positions

    torch.set_num_threads(1)
    start = time.perf_counter()
    net = load_rawpixels(args.model)
    scenario = load_scenario(filename=args.scenario_file)
    spots = heldout_positions(scenario, args.positions)
    points, rows = {}, {}
    for mug in args.mugs.split(","):
        renderer = MugRenderer(condition_scenario(scenario, spots[0], mug_variant=mug))
        frames = [renderer.render(*spot) for spot in spots]
        pred = np.array([net.position_of_frame(f) for f in frames])
        points[mug] = np.array([net.points_of_frame(f) for f in frames])
        err = np.linalg.norm(pred - np.asarray(spots)[:, :2], axis=1) * 1000
        rows[mug] = {"regression_error_mm": {"mean": round(float(err.mean()), 1),
                                             "median": round(float(np.median(err)), 1),
                                             "max": round(float(err.max()), 1)}}
    if "brown" in points:
        for mug, p in points.items():
            rms = np.sqrt(np.mean((p - points["brown"]) ** 2, axis=1))
            rows[mug]["points_rms_from_brown"] = round(float(rms.mean()), 4)
    out = {"benchmark": "rawpixels_mugs", "model": str(args.model), "positions": len(spots),
           "mugs": rows, "wall_s": round(time.perf_counter() - start, 1)}
    if args.json:
        print(json.dumps(out))
    else:
        for mug, row in rows.items():
            print(f"{mug:<16} {row}")


if __name__ == "__main__":
    main()
