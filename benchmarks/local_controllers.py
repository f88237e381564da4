"""Pour success of GPS's initial local controllers in the full simulation.

    python benchmarks/local_controllers.py --json [--conditions 8]
    python benchmarks/local_controllers.py --scenario_file diagrams/sweep.yaml --json
    python benchmarks/local_controllers.py --scenario_file diagrams/sweep.yaml --no_clear_table --json
    python benchmarks/local_controllers.py --scenario_file diagrams/sweep.yaml \
        --gps_state out/sweep.pt.gps_state.pt --json   # after train-policy --out out/sweep.pt

For each training condition (tasks/pour/gps.py): the TVLQR controller from
the KinematicTrajectoryOptimization nominal runs as a LinearGaussianController
(zero noise) on the PR2 in the full world (bottle with 8 almonds, mug,
table), and the almonds are counted after the 5 s horizon. This is what the
global policy is taught to do; it checks that controllers designed on the
arm-only model pour in the world with contacts and almonds. With a sweep
scenario (tasks/sweep/gps.py): the brush, the orange rolling under real
contact and the dustpan; success = the orange's centre in the dustpan
behind its lip (tasks/sweep/success.py).

`--gps_state`: the controllers a train-policy run's saved state holds (its
last C-step's, KL-bounded around the global policy: what the network was
last taught) instead of the initial ones, for as many conditions as it has.
"""

import argparse
import json
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario_file", type=Path, default=ROOT / "diagrams" / "pour.yaml")
    parser.add_argument("--conditions", type=int, default=8)
    parser.add_argument("--no_clear_table", action="store_true",
                        help="sweep: nominals without the arm-table clearance "
                             "(tasks/table_clearance.py), as before it")
    parser.add_argument("--gps_state", type=Path, default=None,
                        help="roll out the last C-step's controllers of this saved GPS state "
                             "(train-policy's OUT.gps_state.pt)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from drake_objattn.diagram import AddObjAttnWorld
    from drake_objattn.gps.mdgps_state import MdgpsConfig
    from drake_objattn.scenario import load_scenario
    from drake_objattn.systems.linear_gaussian_controller import LinearGaussianController
    from drake_objattn.tasks.pour import gps as pour_gps
    from drake_objattn.tasks.pour.conditions import condition_scenario
    from drake_objattn.tasks.pour.success import count_almonds
    from drake_objattn.timing import CONTROL_DT, HORIZON

    scenario = load_scenario(filename=args.scenario_file)
    sweep = scenario.task == "sweep"
    if sweep:
        from drake_objattn.tasks.sweep.gps import SweepGpsProblem
        from drake_objattn.tasks.sweep.success import sweep_objects, sweep_outcome
    if args.gps_state is not None:
        # The state's controllers, in the layouts the policy file beside it
        # records (its conditions, as planned when it was trained).
        from drake_objattn.gps.mdgps_state import saved_controllers
        from drake_objattn.gps.policy_net import load_policy
        from drake_objattn.tasks.sweep.conditions import sweep_scenario, training_poses
        from drake_objattn.torch_io import torch_load

        if not sweep:
            parser.error("--gps_state: only for a sweep scenario")
        suffix = ".gps_state.pt"
        if not args.gps_state.name.endswith(suffix):
            parser.error(f"--gps_state {args.gps_state}: expected train-policy's OUT{suffix}")
        policy_file = args.gps_state.with_name(args.gps_state.name[:-len(suffix)])
        saved = saved_controllers(torch_load(args.gps_state, what="GPS state"))
        poses = training_poses(load_policy(policy_file), scenario)
        if len(poses) != len(saved):
            parser.error(f"--gps_state: {len(saved)} controllers, but {policy_file} records "
                         f"{len(poses)} layouts")
        runs = [(sweep_scenario(scenario, p), c) for p, c in zip(poses, saved)]
    else:
        if sweep:
            problem = SweepGpsProblem(scenario, num_conditions=args.conditions, progress=False,
                                      clear_table=not args.no_clear_table)
        else:
            problem = pour_gps.PourGpsProblem(scenario, num_conditions=args.conditions,
                                              progress=False)
        init_var = MdgpsConfig().init_var
        runs = [(cond.scenario if sweep else condition_scenario(
                    cond.scenario, cond.xy_yaw, num_almonds=scenario.held.num_almonds),
                 problem.initial_controller(i, init_var=init_var))
                for i, cond in enumerate(problem.conditions)]
    rows = []
    for i, (world, policy) in enumerate(runs):
        builder = DiagramBuilder()
        parts = AddObjAttnWorld(builder, world)
        controller = LinearGaussianController.AddToBuilder(
            builder=builder, num_states=14, num_inputs=7, horizon=HORIZON, dt=CONTROL_DT,
            effort_limits=parts.world.pr2.effort_limits)
        builder.Connect(parts.plant.get_state_output_port(parts.world.pr2.arm_instance),
                        controller.get_state_input_port())
        builder.Connect(controller.get_action_output_port(), parts.actuation_input)
        diagram = builder.Build()
        simulator = Simulator(diagram)
        context = simulator.get_mutable_context()
        controller.set_controller(controller.GetMyMutableContextFromRoot(context),
                                  policy.K, policy.k)
        start = time.perf_counter()
        simulator.Initialize()
        simulator.AdvanceTo(HORIZON * CONTROL_DT)
        plant_context = parts.plant.GetMyContextFromRoot(context)
        if sweep:
            fruit, pan = sweep_objects(world)
            counts = sweep_outcome(parts.plant, plant_context, parts.world, fruit=fruit,
                                   dustpan=pan)
        else:
            counts = count_almonds(parts.plant, plant_context, parts.world, mug_name="mug",
                                   almond_radius=world.held.almond_radius)
        rows.append({"condition": i, **counts.as_dict(),
                     "wall_s": round(time.perf_counter() - start, 2)})
    result = {"benchmark": "local_controllers", "scenario": str(args.scenario_file),
              "clear_table": not args.no_clear_table,
              "controllers": ("initial" if args.gps_state is None
                              else f"last C-step of {args.gps_state}"),
              "conditions": rows,
              "success_rate": sum(r["success"] for r in rows) / len(rows)}
    print(json.dumps(result, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
