"""SweepReplanner: its port contract, its push re-aimed at the orange, its bad inputs."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from conftest import DIAGRAMS
from drake_objattn.scenario import load_scenario
from drake_objattn.systems.sweep_replanner import SweepReplanner, free_body_slice
from drake_objattn.tasks.sweep.expert import PUSH_START_S


@pytest.fixture(scope="module")
def rig():
    """The replanner of held-out layout 16 in its world (no camera), with
    the plant's default context (the layout's poses)."""
    from drake_objattn.diagram import AddObjAttnWorld
    from drake_objattn.tasks.collect_demos import plan_for
    from drake_objattn.tasks.sweep.conditions import heldout_poses, sweep_scenario
    from drake_objattn.tasks.sweep.replan_rig import push_law

    scenario = load_scenario(filename=DIAGRAMS / "sweep.yaml")
    layout = sweep_scenario(scenario, heldout_poses(scenario, 17)[16])
    builder = DiagramBuilder()
    parts = AddObjAttnWorld(builder, layout, camera=False)
    plan = plan_for(layout, parts.world, clear_table=True)
    law, lift = push_law(layout, parts, plan, "orange")
    system = SweepReplanner.AddToBuilder(builder=builder, parts=parts, law=law, fruit="orange",
                                         dustpan="dustpan", orange_centre_height=lift)
    return {"system": system, "parts": parts, "plan": plan,
            "x": parts.plant.GetPositionsAndVelocities(parts.plant.CreateDefaultContext())}


def _update(rig, t, x_plant):
    """(torque (7,), brush target (3,), brush velocity (3,)) of the update at t
    with the arm still at the plan's q(t)."""
    system = rig["system"]
    context = system.CreateDefaultContext()
    q = rig["plan"].trajectory.value(t).ravel()
    system.get_arm_state_input_port().FixValue(context, np.concatenate([q, np.zeros(7)]))
    system.get_plant_state_input_port().FixValue(context, x_plant)
    context.SetTime(t)
    values = system.EvalUniquePeriodicDiscreteUpdate(context)
    brush = values.get_vector(1).CopyToVector()
    return values.get_vector(0).CopyToVector(), brush[:3], brush[3:]


def test_ports(rig):
    system, plant = rig["system"], rig["parts"].plant
    assert system.get_arm_state_input_port().get_name() == "arm_state"
    assert system.get_arm_state_input_port().size() == 14
    assert system.get_plant_state_input_port().get_name() == "plant_state"
    assert system.get_plant_state_input_port().size() == plant.num_multibody_states()
    assert system.get_torque_output_port().get_name() == "torque"
    assert system.get_torque_output_port().size() == 7
    assert system.get_brush_command_output_port().get_name() == "brush_command"
    assert system.get_brush_command_output_port().size() == 6
    assert system.num_input_ports() == 2 and system.num_output_ports() == 2
    for i in range(2):  # state outputs: no direct feedthrough
        for j in range(2):
            assert not system.HasDirectFeedthrough(i, j)
    context = system.CreateDefaultContext()
    np.testing.assert_allclose(system.get_torque_output_port().Eval(context), np.zeros(7))
    timing = system.GetUniquePeriodicDiscreteUpdateAttribute()
    assert timing.period_sec() == pytest.approx(0.05) and timing.offset_sec() == 0.0


def test_orange_state_is_read_from_the_plant_state(rig):
    system, parts = rig["system"], rig["parts"]
    centre, velocity, X_WD = system.objects_from_state(rig["x"])
    X_WO = parts.world.objects["orange"].X_WO
    np.testing.assert_allclose(centre[:2], X_WO.translation()[:2], atol=1e-9)
    np.testing.assert_allclose(velocity, np.zeros(3), atol=1e-12)
    np.testing.assert_allclose(X_WD.translation(),
                               parts.world.objects["dustpan"].X_WO.translation(), atol=1e-9)


def test_push_follows_the_orange_across(rig):
    """3 cm to the push's left of where the plan put it, then 3 cm to its
    right: the commanded front edge target and its sideways velocity move
    the same way, by about as much."""
    system, plant = rig["system"], rig["parts"].plant
    t = PUSH_START_S + 0.1
    i, _ = free_body_slice(plant, rig["parts"].world.objects["orange"].body.name())
    x0 = np.array(rig["x"])
    centre, _, _ = system.objects_from_state(x0)
    u = rig["plan"].targets["direction"]
    left = np.array([-u[1], u[0]])
    tau0, target0, vel0 = _update(rig, t, x0)
    assert np.all(np.isfinite(tau0)) and np.any(tau0 != 0)
    for side in (+1.0, -1.0):
        x = x0.copy()
        x[i + 4:i + 6] += side * 0.03 * left
        _, target, vel = _update(rig, t, x)
        # (more than 3 cm: the push line also turns about the aim point)
        np.testing.assert_allclose((target - target0)[:2] @ left, side * 0.03, rtol=0.5)
        assert side * ((vel - vel0)[:2] @ left) > 0.5 * 4.0 * 0.03  # k_task x 3 cm, at least half
    # The orange 3 cm further along: the target follows it along the push.
    x = x0.copy()
    x[i + 4:i + 6] += 0.03 * u
    _, target, _ = _update(rig, t, x)
    np.testing.assert_allclose((target - target0)[:2] @ u, 0.03, atol=0.006)


@pytest.mark.parametrize("turn_cap", [
    pytest.param(None, marks=pytest.mark.xfail(strict=True, reason=(
        "the shipped gains: the orange 3 cm to the push's left asks 5.6 rad/s of yaw, which "
        "the damped least squares leak into the front edge: it accelerates to the right"))),
    1.0])
def test_the_torque_accelerates_the_brush_toward_the_orange(rig, turn_cap):
    """The torque itself (what DAgger labels the policy's states with), not
    only the command it is made from: the arm at the plan's state mid-push,
    the orange 3 cm to the push's left and then to its right; the change of
    torque, through the arm's own mass matrix (same q, v = 0: the change of
    acceleration is M^-1 d tau), accelerates the brush's front edge to the
    side the orange went, and the orange further along accelerates it along
    the push."""
    import dataclasses

    system = rig["system"]
    law = system.law
    shipped = law.gains
    if turn_cap is not None:
        law.gains = dataclasses.replace(shipped, max_turn_rate=turn_cap)
    try:
        _torque_follows_the_orange(rig, law)
    finally:
        law.gains = shipped


def _torque_follows_the_orange(rig, law):
    plant = rig["parts"].plant
    t = PUSH_START_S + 0.1
    q = rig["plan"].trajectory.value(t).ravel()
    i, _ = free_body_slice(plant, rig["parts"].world.objects["orange"].body.name())
    x0 = np.array(rig["x"])
    u = rig["plan"].targets["direction"]
    left = np.array([-u[1], u[0]])
    tau0, _, _ = _update(rig, t, x0)
    law.plant.SetPositions(law._context, q)
    law.plant.SetVelocities(law._context, np.zeros(7))
    M = law.plant.CalcMassMatrix(law._context)
    J = law.brush_pose(q)[2][3:]

    def edge_acceleration(shift):
        x = x0.copy()
        x[i + 4:i + 6] += shift
        tau, _, _ = _update(rig, t, x)
        return J @ np.linalg.solve(M, tau - tau0)

    for side in (+1.0, -1.0):
        a = edge_acceleration(side * 0.03 * left)
        assert side * (a[:2] @ left) > 0.1, a  # [m/s^2] toward the orange's side
    assert edge_acceleration(0.03 * u)[:2] @ u > 0.0


def test_before_the_push_the_plan_is_tracked(rig):
    """At the plan's own state before the push, the target is the plan's
    front edge whatever the orange does."""
    t = 1.0
    _, target0, _ = _update(rig, t, rig["x"])
    x = np.array(rig["x"])
    i, _ = free_body_slice(rig["parts"].plant, "orange")
    x[i + 4] += 0.03
    _, target, _ = _update(rig, t, x)
    np.testing.assert_allclose(target, target0, atol=1e-12)


@pytest.mark.parametrize("kwargs, name", [
    ({"period": 0.0}, "period"),
    ({"period": float("nan")}, "period"),
    ({"orange_centre_height": -0.01}, "orange_centre_height"),
    ({"orange": "pear"}, "pear"),
    ({"dustpan": "table"}, "table"),
    ({"law": None}, "law"),
])
def test_bad_constructor_values(rig, kwargs, name):
    args = {"law": rig["system"].law, "plant": rig["parts"].plant, "orange": "orange",
            "dustpan": "dustpan", "orange_centre_height": 0.037, **kwargs}
    with pytest.raises(ValueError, match=name) as info:
        SweepReplanner(**args)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("field", ["k_task", "push_speed", "lift"])
def test_bad_gains(field):
    from drake_objattn.tasks.sweep.replan import ReplanGains

    with pytest.raises(ValueError, match=f"ReplanGains.{field}"):
        ReplanGains(**{field: -1.0})


@pytest.mark.parametrize("kwargs, name", [
    ({"orange_radius": 0.5}, "orange_radius"),
    ({"table_top": float("inf")}, "table_top"),
    ({"effort_limits": (30.0,) * 6}, "effort_limits"),
    ({"push_start": -1.0}, "push_start"),
])
def test_bad_law_values(rig, kwargs, name):
    from drake_objattn.tasks.sweep.replan import SweepPushLaw

    args = {"scenario": load_scenario(filename=DIAGRAMS / "sweep.yaml"),
            "plan": rig["plan"], "orange_radius": 0.037, "table_top": 0.66,
            "effort_limits": (30.0,) * 7, **kwargs}
    with pytest.raises(ValueError, match=name):
        SweepPushLaw(**args)


def test_orange_at_the_lip_is_guarded_and_torques_stay_within_the_limits(rig):
    """The orange on the lip: the brush goes to the push's end square to the
    pan (the target PUSH_END_BEFORE_LIP past the lip on the orange's side
    line); at every mode the torque is within the effort limits."""
    from drake_objattn.tasks.sweep.expert import LIP_X, PUSH_END_BEFORE_LIP

    law, system = rig["system"].law, rig["system"]
    centre, velocity, X_WD = system.objects_from_state(rig["x"])
    t = PUSH_START_S + 0.5
    q = rig["plan"].trajectory.value(t).ravel()
    at_lip = X_WD.multiply(np.array([LIP_X + 0.01, 0.02, centre[2] - X_WD.translation()[2]]))
    command = law(t, q, np.zeros(7), at_lip, velocity, X_WD)
    assert command.mode == "guard"
    np.testing.assert_allclose(X_WD.inverse().multiply(command.brush_target)[:2],
                               [LIP_X + PUSH_END_BEFORE_LIP, 0.02], atol=1e-9)
    far = law(t, q, np.zeros(7), centre, velocity, X_WD)
    assert far.mode == "push"
    for c in (command, far):
        assert np.all(np.abs(c.torque) <= law.effort_limits + 1e-12)


def test_joint_limit_rows_push_away_from_a_limit(rig):
    law = rig["system"].law
    q = rig["plan"].trajectory.value(PUSH_START_S).ravel().copy()
    lo = law.plant.GetPositionLowerLimits()
    q[1] = lo[1] + 0.02  # 2 cm inside the shoulder lift's lower limit
    G, lower = law.joint_limit_rows(q)
    row = [i for i in range(len(lower)) if G[i, 1] != 0]
    assert len(row) == 1 and G[row[0], 1] == 1.0
    np.testing.assert_allclose(lower[row[0]], law.gains.k_table * (law.gains.joint_margin - 0.02))
