"""How often the attended box moves off the mug while the arm pours.

    python benchmarks/nu_occlusion.py --json [--conditions 4]

Renders the head camera every 0.1 s along each condition's nominal arm motion
(tasks/pour/gps.py), runs the real perception and the frozen attention, and
reports the fraction of frames whose hard-argmax box overlaps the first
frame's box by IoU < 0.5 (the arm and the bottle hide the mug). This is why
the closed loop latches nu on the first frame (TaskAttention(latch=True)).
"""

import argparse
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario_file", type=Path, default=ROOT / "diagrams" / "pour.yaml")
    parser.add_argument("--attention", type=Path, default=ROOT / "attention" / "pour_brown.pt")
    parser.add_argument("--conditions", type=int, default=4)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    from drake_objattn.attention.model import load_attention
    from drake_objattn.attention.pipeline import perception_for
    from drake_objattn.perception.boxes import box_iou_np
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.pour import gps as pour_gps

    scenario = load_scenario(filename=args.scenario_file)
    problem = pour_gps.PourGpsProblem(scenario, num_conditions=args.conditions, progress=False)
    attention = load_attention(args.attention)
    perception = perception_for(attention)
    rows = []
    for cond, station in zip(problem.conditions, problem.stations):
        nu = pour_gps.render_nu(station, cond.nominal.x, perception, attention)[::2, 0]
        iou = box_iou_np(nu[:1], nu)[0]
        rows.append({"condition": cond.index, "frames": len(nu),
                     "moved_fraction": round(float(np.mean(iou < 0.5)), 3),
                     "first_moved_at_s": (round(float(np.argmax(iou < 0.5)) * 0.1, 1)
                                          if np.any(iou < 0.5) else None)})
    result = {"benchmark": "nu_occlusion", "conditions": rows,
              "moved_fraction_mean": round(float(np.mean([r["moved_fraction"] for r in rows])), 3)}
    print(json.dumps(result, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
