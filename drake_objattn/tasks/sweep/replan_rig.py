"""The re-planning sweep teacher closed loop: the world of one layout (no
camera: the teacher reads the plant's state) with the SweepReplanner's
torque through a TorqueOutput into the arm (benchmarks/expert_sweep.py
--teacher replan), and the cost of one teacher step."""

from __future__ import annotations

import dataclasses

from drake_objattn.tasks.sweep.replan import ReplanGains, SweepPushLaw


@dataclasses.dataclass
class ReplanRig:
    """A built diagram: the world (no camera) + the re-planning teacher."""

    diagram: object
    parts: object
    replanner: object
    plan: object


def push_law(scenario, parts, plan, fruit: str, gains: ReplanGains | None = None):
    """(SweepPushLaw for the layout's world `parts` tracking `plan`, the
    fruit's centre height over its body origin [m])."""
    from drake_objattn.systems.torque_output import PR2_ARM_EFFORT_LIMITS
    from drake_objattn.tasks.sweep.success import fruit_centre_offset

    lift = fruit_centre_offset(parts.world, fruit)
    law = SweepPushLaw(scenario=scenario, plan=plan, orange_radius=lift,
                       table_top=parts.world.table_top_z, effort_limits=PR2_ARM_EFFORT_LIMITS,
                       gains=gains)
    return law, lift


def build_replan_rig(scenario, *, gains: ReplanGains | None = None, meshcat=None) -> ReplanRig:
    """The world of `scenario` (one layout; no camera: the teacher reads the
    plant's state) with the SweepReplanner's torque through a TorqueOutput
    into the arm's actuation. Raises PlanningError when the layout's
    cleared plan is out of reach."""
    from pydrake.systems.framework import DiagramBuilder

    from drake_objattn.diagram import AddObjAttnWorld
    from drake_objattn.systems.sweep_replanner import SweepReplanner
    from drake_objattn.systems.torque_output import TorqueOutput
    from drake_objattn.tasks.collect_demos import plan_for
    from drake_objattn.tasks.sweep.success import sweep_objects

    if scenario.task != "sweep":
        raise ValueError(f"the re-planning teacher needs a sweep scenario, got {scenario.task!r}")
    fruit, pan = sweep_objects(scenario)
    builder = DiagramBuilder()
    parts = AddObjAttnWorld(builder, scenario, meshcat=meshcat, camera=False)
    plan = plan_for(scenario, parts.world, clear_table=True)
    law, lift = push_law(scenario, parts, plan, fruit, gains)
    replanner = SweepReplanner.AddToBuilder(builder=builder, parts=parts, law=law, fruit=fruit,
                                            dustpan=pan, orange_centre_height=lift)
    output = TorqueOutput.AddToBuilder(builder=builder)
    builder.Connect(replanner.get_torque_output_port(), output.get_torque_command_input_port())
    builder.Connect(output.get_actuation_output_port(), parts.actuation_input)
    builder.ExportOutput(replanner.get_torque_output_port(), "pr2.actuation_command")
    builder.ExportOutput(replanner.get_brush_command_output_port(), "teacher.brush_command")
    diagram = builder.Build()
    diagram.set_name("replan_sweep")
    return ReplanRig(diagram, parts, replanner, plan)


def teacher_step_ms(rig: ReplanRig, plant_context, *, repeats: int = 20) -> float:
    """Mean wall time [ms] of one teacher step (the SweepReplanner's law on
    the world's state in `plant_context`, as at a push step: t = 3.5 s)."""
    import time

    plant, replanner = rig.parts.plant, rig.replanner
    arm = plant.GetPositionsAndVelocities(plant_context, rig.parts.world.pr2.arm_instance)
    x = plant.GetPositionsAndVelocities(plant_context)
    start = time.perf_counter()
    for _ in range(repeats):
        centre, velocity, X_WD = replanner.objects_from_state(x)
        replanner.law(3.5, arm[:7], arm[7:], centre, velocity, X_WD)
    return round(1e3 * (time.perf_counter() - start) / repeats, 3)
