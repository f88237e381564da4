"""Counterbalance system contract and values."""

import numpy as np
import pytest

from drake_objattn.scenario import load_scenario
from drake_objattn.systems.counterbalance import Counterbalance
from drake_objattn.world.counterbalance import make_counterbalance_plant, payload_in_bottle
from pydrake.systems.framework import DiagramBuilder

from conftest import DIAGRAMS


@pytest.fixture(scope="module")
def pour():
    return load_scenario(filename=DIAGRAMS / "pour.yaml")


def _system(scenario):
    builder = DiagramBuilder()
    system = Counterbalance.AddToBuilder(builder=builder, scenario=scenario)
    return system


def test_ports_and_feedthrough(pour):
    system = _system(pour)
    assert system.get_arm_state_input_port().get_name() == "arm_state"
    assert system.get_arm_state_input_port().size() == 14
    assert system.get_torque_output_port().get_name() == "torque"
    assert system.get_torque_output_port().size() == 7
    assert system.num_continuous_states() == 0 and system.num_discrete_state_groups() == 0
    assert system.HasDirectFeedthrough(0, 0)


def test_torque_cancels_the_payload_gravity(pour):
    system = _system(pour)
    context = system.CreateDefaultContext()
    q = np.asarray(pour.pr2.right_arm_q0)
    system.get_arm_state_input_port().FixValue(context, np.concatenate([q, np.zeros(7)]))
    tau = system.get_torque_output_port().Eval(context)
    plant, _ = make_counterbalance_plant(pour)
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, q)
    np.testing.assert_allclose(tau, -plant.CalcGravityGeneralizedForces(plant_context), atol=1e-12)
    mass, _ = payload_in_bottle(pour)
    assert mass == pytest.approx(pour.held.num_almonds * pour.held.almond_mass)
    # Only the almonds are carried in gravity_off mode: a few 1e-2 N m at most.
    assert 1e-4 < np.abs(tau).max() < 0.2


def test_compensation_mode_carries_the_whole_arm(pour):
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    scenario.pr2.counterbalance = "compensation"
    system = _system(scenario)
    context = system.CreateDefaultContext()
    system.get_arm_state_input_port().FixValue(context, np.zeros(14))
    tau = system.get_torque_output_port().Eval(context)
    # The straight arm's ~49 N m on the shoulder lift (the facts' 49.33 less
    # the dropped placeholders' share): more than its 30 N m motor could
    # give, and not more than the arm and the almonds weigh.
    assert -49.33 - 1.5 < tau[1] < -30.0
    # Componentwise: the arm alone plus gravity_off's payload of almonds.
    arm, _ = make_counterbalance_plant(scenario, payload=False)
    arm_context = arm.CreateDefaultContext()
    arm.SetPositions(arm_context, np.zeros(7))
    payload = load_scenario(filename=DIAGRAMS / "pour.yaml")
    payload_system = _system(payload)
    payload_context = payload_system.CreateDefaultContext()
    payload_system.get_arm_state_input_port().FixValue(payload_context, np.zeros(14))
    np.testing.assert_allclose(
        tau, -arm.CalcGravityGeneralizedForces(arm_context)
        + payload_system.get_torque_output_port().Eval(payload_context), atol=1e-9)


def test_no_payload_without_bottle():
    scenario = load_scenario(text="held: {kind: none}")
    assert payload_in_bottle(scenario) == (0.0, pytest.approx(np.zeros(3)))
