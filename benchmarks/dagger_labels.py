"""What the sweep's DAgger data hold (train-policy --method dagger's
OUT.dagger_state.pt): per iteration the teacher's share, the labelled
states, the share of labels at a joint's effort limit before and after the
push's start, and the trained policy's RMS torque error on them [N m].

    python benchmarks/dagger_labels.py --policy OUT.pt --json

A teacher's label at a state far from its own path is a saturated torque;
a network can fit those on average and still not sweep.
"""

import argparse
import json
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", type=Path, required=True,
                        help="a train-policy --method dagger output (its .dagger_state.pt beside it)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    import numpy as np
    import torch

    from drake_objattn.gps.policy_net import load_policy
    from drake_objattn.systems.torque_output import PR2_ARM_EFFORT_LIMITS
    from drake_objattn.tasks.sweep.expert import PUSH_START_S
    from drake_objattn.tasks.sweep.train_dagger import dagger_state_path
    from drake_objattn.timing import CONTROL_DT, HORIZON
    from drake_objattn.torch_io import torch_load

    state = torch_load(dagger_state_path(args.policy), what="DAgger state")
    net = load_policy(args.policy)
    limits = np.asarray(PR2_ARM_EFFORT_LIMITS)
    push = int(round(PUSH_START_S / CONTROL_DT))
    rows = []
    for h, obs, labels in zip(state["history"], state["obs"], state["labels"]):
        u = labels.numpy()
        with torch.no_grad():
            err = net(obs).numpy() - u
        step = np.tile(np.arange(HORIZON), len(u) // HORIZON)
        saturated = (np.abs(u) >= limits - 1e-3).any(axis=1)
        rows.append({"iteration": h["iteration"], "beta": h["beta"], "states": len(u),
                     "saturated_before_push": round(float(saturated[step < push].mean()), 3),
                     "saturated_from_push": round(float(saturated[step >= push].mean()), 3),
                     "label_rms_nm": [round(float(v), 2) for v in np.sqrt((u ** 2).mean(axis=0))],
                     "fit_rms_nm": [round(float(v), 2) for v in np.sqrt((err ** 2).mean(axis=0))]})
    print(json.dumps({"benchmark": "dagger_labels", "policy": str(args.policy), "iterations": rows},
                     indent=None if args.json else 2))


if __name__ == "__main__":
    main()
