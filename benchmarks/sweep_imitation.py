"""What GPS taught the sweep policy, and what the network learned of it, on
the policy's own training layouts, in GPS's own sampling loop.

    python benchmarks/sweep_imitation.py --policy out/sweep.pt --gps_state out/sweep.pt.gps_state.pt --json
    python benchmarks/sweep_imitation.py --policy policies/sweep.pt --json

Each rollout runs in the training layout's full contact world the way GPS
samples it (tasks/sweep/contact_sampler.ContactWorld: the torque held over
each control period, the orange rolling under real contact), noise-free:

* `controllers` (with --gps_state): each condition's local controller of the
  state's last C-step, u = K_t x + k_t (plus `--noise` times its own
  sqrt(Sigma_t), seeded by --seed: how far the outcome moves under a
  perturbation the size of GPS's on-policy noise, 0.1);
* `network`: the global policy fed the nu of the expert's full-contact
  rollout of the layout (tasks/sweep/gps.expert_nu), as GPS trains it, not
  the closed loop's own camera.

Against `objattn evaluate --training_layouts` (the closed loop: camera,
proposals, attention) and `benchmarks/expert_sweep.py --training_layouts`
(the teacher), the drop from each to the next is what the network's fit and
the closed loop's nu cost. Success: tasks/sweep/success.py.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", type=Path, required=True)
    parser.add_argument("--gps_state", type=Path, default=None,
                        help="also roll out this saved GPS state's last C-step controllers")
    parser.add_argument("--scenario_file", type=Path, default=ROOT / "diagrams" / "sweep.yaml")
    parser.add_argument("--positions", type=int, default=None,
                        help="the first N training layouts (default: all)")
    parser.add_argument("--noise", type=float, default=0.0,
                        help="controllers: noise std in units of their sqrt(Sigma_t)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    import torch
    from tqdm import tqdm

    from drake_objattn.attention.model import load_attention
    from drake_objattn.attention.pipeline import perception_for
    from drake_objattn.gps.mdgps_state import saved_controllers
    from drake_objattn.gps.policy_net import load_policy
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.loaded_policy import policy_attention_path
    from drake_objattn.tasks.pour.sampling import policy_rollout
    from drake_objattn.tasks.success_cells import wilson_interval
    from drake_objattn.tasks.sweep.conditions import flat_pose, sweep_scenario, training_poses
    from drake_objattn.tasks.sweep.contact_sampler import (
        ContactSpec,
        contact_world,
        controller_rollout,
    )
    from drake_objattn.tasks.sweep.gps import expert_nu
    from drake_objattn.timing import CONTROL_DT, HORIZON
    from drake_objattn.torch_io import torch_load

    torch.set_num_threads(1)
    scenario = load_scenario(filename=args.scenario_file)
    policy = load_policy(args.policy)
    poses = training_poses(policy, scenario)
    if not poses:
        parser.error(f"--policy {args.policy}: records no GPS training layouts")
    n = len(poses) if args.positions is None else args.positions
    if not 1 <= n <= len(poses):
        parser.error(f"--positions {n}: {args.policy} records {len(poses)} training layouts")
    controllers = None
    if args.gps_state is not None:
        controllers = saved_controllers(torch_load(args.gps_state, what="GPS state"))
        if len(controllers) != len(poses):
            parser.error(f"--gps_state: {len(controllers)} controllers, but {args.policy} "
                         f"records {len(poses)} layouts")
    attention_path = policy_attention_path(policy, args.policy, None)
    attention = perception = None
    if attention_path is not None:
        attention = load_attention(attention_path)
        perception = perception_for(attention)
    x0 = np.concatenate([np.asarray(scenario.pr2.right_arm_q0, float), np.zeros(7)])
    rng = np.random.default_rng(args.seed)
    rows, start = [], time.perf_counter()
    for i in tqdm(range(n), desc="sweep imitation", unit="layout", disable=args.json):
        cond = sweep_scenario(scenario, poses[i])
        world, kinematics = contact_world(ContactSpec(cond, HORIZON, CONTROL_DT, x0))
        row = {"layout": i, "pose": [round(v, 4) for v in flat_pose(poses[i], scenario)]}
        if controllers is not None:
            c = controllers[i]
            noise = (args.noise * np.einsum("tij,tj->ti", c.chol_cov,
                                            rng.standard_normal((HORIZON, c.k.shape[1])))
                     if args.noise else None)
            controller_rollout(world, x0, c, noise, horizon=HORIZON)
            row["controller"] = world.outcome().as_dict()
        nu = (expert_nu(cond, perception, attention).nu if attention is not None
              else np.zeros((HORIZON, 0, 4), np.float32))
        world.reset(x0)
        policy_rollout(kinematics, world, x0, nu, policy.act_on_observation, None,
                       horizon=HORIZON)
        row["network"] = world.outcome().as_dict()
        rows.append(row)

    def cell(key):
        ok = [r[key]["success"] for r in rows if key in r]
        if not ok:
            return None
        k = int(sum(ok))
        return {"k": k, "n": len(ok), "ci95": wilson_interval(k, len(ok)),
                "failed": [r["layout"] for r in rows if key in r and not r[key]["success"]]}

    result = {"benchmark": "sweep_imitation", "policy": str(args.policy),
              "gps_state": None if args.gps_state is None else str(args.gps_state),
              "attention": attention_path, "noise": args.noise, "seed": args.seed,
              "controllers": cell("controller"), "network": cell("network"),
              "wall_s": round(time.perf_counter() - start, 1), "rollouts": rows}
    print(json.dumps(result, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
