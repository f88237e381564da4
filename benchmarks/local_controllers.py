"""Pour success of GPS's initial local controllers in the full simulation.

    python benchmarks/local_controllers.py --json [--conditions 8]
    python benchmarks/local_controllers.py --scenario_file diagrams/sweep.yaml --json
    python benchmarks/local_controllers.py --scenario_file diagrams/sweep.yaml --no_clear_table --json

For each training condition (tasks/pour/gps.py): the TVLQR controller from
the KinematicTrajectoryOptimization nominal runs as a LinearGaussianController
(zero noise) on the PR2 in the full world (bottle with 8 almonds, mug,
table), and the almonds are counted after the 5 s horizon. This is what the
global policy is taught to do; it checks that controllers designed on the
arm-only model pour in the world with contacts and almonds. With a sweep
scenario (tasks/sweep/gps.py): the brush, the orange rolling under real
contact and the dustpan; success = the orange's centre in the dustpan
behind its lip (tasks/sweep/success.py).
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
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from drake_objattn.diagram import AddObjAttnWorld
    from drake_objattn.gps.mdgps import MdgpsConfig
    from drake_objattn.scenario import load_scenario
    from drake_objattn.systems.linear_gaussian_controller import LinearGaussianController
    from drake_objattn.tasks.pour import gps as pour_gps
    from drake_objattn.tasks.pour.conditions import condition_scenario
    from drake_objattn.tasks.pour.success import count_almonds

    scenario = load_scenario(filename=args.scenario_file)
    sweep = scenario.task == "sweep"
    if sweep:
        from drake_objattn.tasks.sweep.gps import SweepGpsProblem
        from drake_objattn.tasks.sweep.success import sweep_objects, sweep_outcome

        problem = SweepGpsProblem(scenario, num_conditions=args.conditions, progress=False,
                                  clear_table=not args.no_clear_table)
    else:
        problem = pour_gps.PourGpsProblem(scenario, num_conditions=args.conditions,
                                          progress=False)
    rows = []
    for i, cond in enumerate(problem.conditions):
        policy = problem.initial_controller(i, init_var=MdgpsConfig().init_var)
        world = (cond.scenario if sweep else condition_scenario(
            cond.scenario, cond.xy_yaw, num_almonds=scenario.held.num_almonds))
        builder = DiagramBuilder()
        parts = AddObjAttnWorld(builder, world)
        controller = LinearGaussianController.AddToBuilder(
            builder=builder, num_states=14, num_inputs=7, horizon=problem.T, dt=problem.dt,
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
        simulator.AdvanceTo(problem.T * problem.dt)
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
              "conditions": rows,
              "success_rate": sum(r["success"] for r in rows) / len(rows)}
    print(json.dumps(result, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
