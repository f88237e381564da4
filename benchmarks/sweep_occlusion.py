"""What occlusion costs the sweep's nu, and what the hold of the last
confident box saves.

    python benchmarks/sweep_occlusion.py --positions 8 --json
    python benchmarks/sweep_occlusion.py --positions 0 --policy policies/sweep.pt --eval_positions 16 --json

Part 1 (`--positions N`, the nu the policy is trained on): along the
scripted expert's full-contact rollout at N held-out layouts
(tasks/sweep/gps.expert_nu: the real head camera, proposals, f(o) and the
frozen attention at every control step), each vector's box centre against
its object's true centre projected into the image (seen or hidden; the
label image says whether at least 20 pixels are visible), with the hold
(TaskAttention(hold_below=HOLD_BELOW), what the policy sees) and without it
(the raw per-frame argmax). Errors in pixels of the 320x240 image; "wrong"
= centre more than 30 px off (another object).

Part 2 (`--policy P`): the policy's closed-loop success at the evaluation's
held-out layouts with the hold and without it (hold_below=0), k/n with the
Wilson interval (tasks/evaluate_sweep.evaluate_sweep).
"""

import argparse
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def rehold(trace, hold_below: float) -> np.ndarray:
    """(T, M, 4) the trace's raw per-frame nu under the hold rule at `hold_below`."""
    from drake_objattn.systems.task_attention import hold_confident

    M = trace.nu_raw.shape[1]
    held, confident = np.zeros((M, 5), np.float32), np.zeros(M, bool)
    out = np.zeros_like(trace.nu_raw)
    for k in range(len(trace.nu_raw)):
        frame = np.hstack([trace.nu_raw[k], trace.prob[k][:, None]])
        held, confident = hold_confident(held, confident, frame, hold_below)
        out[k] = held[:, :4]
    return out


def nu_errors(traces, image_size, thresholds=()) -> dict:
    W, H = image_size
    out = {}
    for j, name in enumerate(["orange", "dustpan"]):
        rows = {}
        for which in ("held", "raw", *[f"hold_below_{t:g}" for t in thresholds]):
            errs = {"seen": [], "hidden": []}
            for tr in traces:
                nu = (tr.nu if which == "held" else tr.nu_raw if which == "raw"
                      else rehold(tr, float(which.rsplit("_", 1)[1])))
                c = 0.5 * (nu[:, j, :2] + nu[:, j, 2:])
                e = np.hypot((c[:, 0] - tr.centre[:, j, 0]) * W, (c[:, 1] - tr.centre[:, j, 1]) * H)
                hidden = np.isnan(tr.gt[:, j, 0])
                errs["hidden"].extend(e[hidden].tolist())
                errs["seen"].extend(e[~hidden].tolist())
            rows[which] = {k: ({"frames": len(v), "median_px": round(float(np.median(v)), 1),
                                "mean_px": round(float(np.mean(v)), 1),
                                "p90_px": round(float(np.percentile(v, 90)), 1),
                                "wrong_frac": round(float(np.mean(np.asarray(v) > 30)), 3)}
                               if v else {"frames": 0}) for k, v in errs.items()}
        out[name] = rows
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario_file", type=Path, default=ROOT / "diagrams" / "sweep.yaml")
    parser.add_argument("--attention", type=Path,
                        default=ROOT / "attention" / "sweep_orange_dustpan.pt")
    parser.add_argument("--positions", type=int, default=8, help="expert layouts (part 1)")
    parser.add_argument("--policy", type=Path, default=None, help="part 2: this policy")
    parser.add_argument("--eval_positions", type=int, default=16)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--thresholds", default="",
                        help="part 1: also these hold thresholds (comma-separated), "
                             "re-held offline from the same frames")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    from drake_objattn.scenario import load_scenario
    from drake_objattn.systems.task_attention import SWEEP_HOLD_BELOW as HOLD_BELOW

    scenario = load_scenario(filename=args.scenario_file)
    result = {"benchmark": "sweep_occlusion", "hold_below": HOLD_BELOW}
    if args.positions > 0:
        from drake_objattn.attention.model import load_attention
        from drake_objattn.attention.pipeline import perception_for
        from drake_objattn.tasks.planning import PlanningError
        from drake_objattn.tasks.sweep.conditions import heldout_poses, sweep_scenario
        from drake_objattn.tasks.sweep.gps import expert_nu

        model = load_attention(args.attention)
        perception = perception_for(model)
        traces, skipped = [], 0
        for poses in heldout_poses(scenario, args.positions):
            try:
                traces.append(expert_nu(sweep_scenario(scenario, poses), perception, model,
                                        clear_table=False))  # the demonstrations' plan
            except PlanningError:
                skipped += 1
        size = (scenario.camera.width, scenario.camera.height)
        result["expert_nu"] = {"layouts": len(traces), "unreachable": skipped,
                               "image": list(size), **nu_errors(traces, size, [float(t) for t in args.thresholds.split(",") if t])}
    if args.policy is not None:
        from drake_objattn.tasks.evaluate_sweep import evaluate_sweep

        result["closed_loop"] = {}
        for label, hold in (("hold", None), ("no_hold", 0.0)):
            r = evaluate_sweep(args.policy, scenario, positions=args.eval_positions,
                               replay_dir=None, progress=False, workers=args.workers,
                               hold_below=hold)
            result["closed_loop"][label] = {**next(iter(r["cells"].values())),
                                            "successes": [bool(x["success"])
                                                          for x in r["rollouts"]]}
    print(json.dumps(result, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
