"""TorqueOutput contract: effort-limit clipping and the latched non-finite guard."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator, SimulatorStatus
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_objattn.systems.torque_output import PR2_ARM_EFFORT_LIMITS, TorqueOutput

LIMITS = np.array([30.0, 30.0, 30.0, 30.0, 30.0, 10.0, 10.0])


class _HeldCommand(LeafSystem):
    """A command held by a periodic unrestricted update (like the GPS controller).

    Outputs `value` except `bad` in joint 2 at the update times t >= t_bad
    (only at t_bad itself if `once`).
    """

    def __init__(self, *, value, bad, t_bad, period=0.05, once=False):
        super().__init__()
        self._value, self._bad, self._t_bad, self._once = np.asarray(value), bad, t_bad, once
        self._period = period
        self._held = self.DeclareDiscreteState(7)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        self._command_port = self.DeclareStateOutputPort("command", self._held)

    def get_command_output_port(self):
        return self._command_port

    def _update(self, context, state):
        t = context.get_time()
        command = self._value.copy()
        if t >= self._t_bad - 1e-9 and (not self._once or t < self._t_bad + self._period / 2):
            command[2] = self._bad
        state.get_mutable_discrete_state(self._held).SetFromVector(command)


#: The two ways of checking the command: at every step, or at the update
#: times of the system holding it (the source's 0.05 s, offset 0).
CHECKS = [None, 0.05]


def _simulation(*, bad, t_bad=0.3, once=False, value=50.0, check_period=None):
    builder = DiagramBuilder()
    source = builder.AddNamedSystem(
        "source", _HeldCommand(value=np.full(7, value), bad=bad, t_bad=t_bad, once=once))
    system = TorqueOutput.AddToBuilder(builder=builder, effort_limits=LIMITS,
                                       check_period=check_period)
    builder.Connect(source.get_command_output_port(), system.get_torque_command_input_port())
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    return simulator, system


def test_ports_feedthrough_and_state():
    system = TorqueOutput()
    command = system.get_torque_command_input_port()
    actuation = system.get_actuation_output_port()
    terminated = system.get_terminated_output_port()
    assert (command.get_name(), command.size()) == ("torque_command", 7)
    assert (actuation.get_name(), actuation.size()) == ("actuation", 7)
    assert (terminated.get_name(), terminated.size()) == ("terminated", 1)
    assert system.HasDirectFeedthrough(command.get_index(), actuation.get_index())
    assert not system.HasDirectFeedthrough(command.get_index(), terminated.get_index())
    assert system.num_continuous_states() == 0
    assert system.num_discrete_state_groups() == 1
    np.testing.assert_allclose(system.effort_limits, PR2_ARM_EFFORT_LIMITS)


def test_add_to_builder_names_the_system():
    builder = DiagramBuilder()
    system = TorqueOutput.AddToBuilder(builder=builder)
    assert system.get_name() == "torque_output"
    np.testing.assert_allclose(system.effort_limits, LIMITS)


def test_command_is_clipped_to_the_effort_limits():
    system = TorqueOutput(effort_limits=LIMITS)
    context = system.CreateDefaultContext()
    command = np.array([50.0, -50.0, 12.5, -29.0, 0.0, 12.0, -11.0])
    system.get_torque_command_input_port().FixValue(context, command)
    np.testing.assert_allclose(system.get_actuation_output_port().Eval(context),
                               [30.0, -30.0, 12.5, -29.0, 0.0, 10.0, -10.0], atol=0)
    np.testing.assert_allclose(system.get_terminated_output_port().Eval(context), [0.0])
    inside = np.array([1.0, -2.0, 3.0, -4.0, 5.0, -6.0, 7.0])
    system.get_torque_command_input_port().FixValue(context, inside)
    np.testing.assert_allclose(system.get_actuation_output_port().Eval(context), inside, atol=0)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_command_gives_zero_torque_at_once(bad):
    system = TorqueOutput(effort_limits=LIMITS)
    context = system.CreateDefaultContext()
    command = np.full(7, 5.0)
    command[3] = bad
    system.get_torque_command_input_port().FixValue(context, command)
    np.testing.assert_allclose(system.get_actuation_output_port().Eval(context), np.zeros(7),
                               atol=0)
    assert not system.is_terminated(context)  # latched only by the per-step event


@pytest.mark.parametrize("check_period", CHECKS)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_simulator_stops_at_the_non_finite_command(bad, check_period):
    simulator, system = _simulation(bad=bad, t_bad=0.3, check_period=check_period)
    status = simulator.AdvanceTo(1.0)
    assert status.reason() == SimulatorStatus.ReturnReason.kReachedTerminationCondition
    assert status.return_time() == pytest.approx(0.3)
    assert simulator.get_context().get_time() == pytest.approx(0.3)
    assert "non-finite torque command" in status.message()
    assert status.system() is system
    context = system.GetMyContextFromRoot(simulator.get_context())
    assert system.is_terminated(context)
    np.testing.assert_allclose(system.get_terminated_output_port().Eval(context), [1.0])
    np.testing.assert_allclose(system.get_actuation_output_port().Eval(context), np.zeros(7),
                               atol=0)


@pytest.mark.parametrize("check_period", CHECKS)
def test_finite_commands_run_to_the_end(check_period):
    simulator, system = _simulation(bad=np.nan, t_bad=10.0, check_period=check_period)
    status = simulator.AdvanceTo(1.0)
    assert status.reason() == SimulatorStatus.ReturnReason.kReachedBoundaryTime
    context = system.GetMyContextFromRoot(simulator.get_context())
    assert not system.is_terminated(context)
    np.testing.assert_allclose(system.get_actuation_output_port().Eval(context),
                               np.clip(np.full(7, 50.0), -LIMITS, LIMITS), atol=0)


@pytest.mark.parametrize("check_period", CHECKS)
def test_termination_stays_latched_after_the_command_recovers(check_period):
    simulator, system = _simulation(bad=np.nan, t_bad=0.3, once=True, check_period=check_period)
    assert simulator.AdvanceTo(1.0).return_time() == pytest.approx(0.3)
    # The source goes back to a finite command at 0.35; the latch holds.
    status = simulator.AdvanceTo(1.0)
    assert status.reason() == SimulatorStatus.ReturnReason.kReachedTerminationCondition
    assert "latched" in status.message()
    diagram = simulator.get_system()
    source = diagram.GetSubsystemByName("source")
    root = simulator.get_mutable_context()
    source.GetMyMutableContextFromRoot(root).SetDiscreteState(np.full(7, 1.0))
    context = system.GetMyContextFromRoot(root)
    np.testing.assert_allclose(system.get_torque_command_input_port().Eval(context),
                               np.full(7, 1.0))
    np.testing.assert_allclose(system.get_actuation_output_port().Eval(context), np.zeros(7),
                               atol=0)
    # A fresh default state clears the latch.
    system.SetDefaultContext(system.GetMyMutableContextFromRoot(root))
    np.testing.assert_allclose(system.get_actuation_output_port().Eval(context), np.full(7, 1.0))


@pytest.mark.parametrize("limits, match", [
    ([30.0] * 6, r"must have shape \(7,\), got \(6,\)"),
    (np.ones((7, 1)), r"got \(7, 1\)"),
    ([30.0, 30.0, 30.0, 0.0, 30.0, 10.0, 10.0], r"0\.0.*must be finite and > 0"),
    ([30.0, 30.0, 30.0, 30.0, 30.0, -10.0, 10.0], r"-10\.0.*must be finite and > 0"),
    ([30.0, 30.0, 30.0, 30.0, 30.0, np.nan, 10.0], r"nan.*must be finite and > 0"),
])
def test_bad_effort_limits_raise(limits, match):
    with pytest.raises(ValueError, match=r"(?s)effort_limits=.*" + match):
        TorqueOutput(effort_limits=limits)


def test_a_periodic_check_runs_only_at_its_update_times():
    """A periodic check is one discrete update at its (period, offset); the
    default is a per-step event (no periodic update)."""
    timing = TorqueOutput(check_period=0.05, check_offset=4e-3
                          ).GetUniquePeriodicDiscreteUpdateAttribute()
    assert (timing.period_sec(), timing.offset_sec()) == (0.05, 4e-3)
    assert TorqueOutput().GetUniquePeriodicDiscreteUpdateAttribute() is None  # per step


@pytest.mark.parametrize("period, offset, match", [
    (0.0, 0.0, r"check_period=0\.0 must be > 0"),
    (0.05, 0.05, r"check_offset=0\.05 must be in \[0, 0\.05\)"),
    (0.05, -1e-3, r"check_offset=-0\.001"),
])
def test_bad_check_times_raise(period, offset, match):
    with pytest.raises(ValueError, match=match):
        TorqueOutput(check_period=period, check_offset=offset)
