"""The closed-loop diagram wires camera -> perception -> attention -> policy
-> torque output -> PR2 and runs."""

import numpy as np
import pytest
import torch
from pydrake.systems.analysis import Simulator

from drake_objattn.closed_loop import MakeClosedLoopDiagram
from drake_objattn.attention.model import load_attention
from drake_objattn.gps.policy_net import PolicyConfig, PolicyNet
from drake_objattn.scenario import load_scenario
from drake_objattn.systems.perception import Perception

from conftest import DIAGRAMS, ROOT


def _policy(m):
    policy = PolicyNet(PolicyConfig(num_vectors=m), generator=torch.Generator().manual_seed(0))
    policy.set_normalization(np.zeros(20 + 4 * m), np.ones(20 + 4 * m), np.full(7, 0.05))
    return policy


def test_closed_loop_runs_with_the_attention_on_the_mug():
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    loop = MakeClosedLoopDiagram(scenario, perception=Perception(),
                                 attention_model=load_attention(ROOT / "attention" / "pour_brown.pt"),
                                 policy=_policy(1))
    names = {s.get_name() for s in loop.diagram.GetSystems()}
    assert {"camera", "region_proposer", "object_featurizer", "task_attention", "policy",
            "torque_output", "robot_features", "plant"} <= names
    simulator = Simulator(loop.diagram)
    simulator.AdvanceTo(0.3)
    context = simulator.get_context()
    assert loop.diagram.GetOutputPort("policy.terminated").Eval(context)[0] == 0.0
    nu = loop.diagram.GetOutputPort("attention.nu").Eval(context)
    assert 0.0 <= nu[0] < nu[2] <= 1.0 and 0.0 <= nu[1] < nu[3] <= 1.0 and nu[4] > 0.5
    applied = loop.diagram.GetOutputPort("pr2.actuation_applied").Eval(context)
    assert np.all(np.abs(applied) <= 0.05 + 1e-9) and np.any(applied != 0)


def test_no_vision_policy_runs_without_perception():
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    loop = MakeClosedLoopDiagram(scenario, perception=None, attention_model=None,
                                 policy=_policy(0))
    assert "region_proposer" not in {s.get_name() for s in loop.diagram.GetSystems()}
    Simulator(loop.diagram).AdvanceTo(0.2)


def test_policy_and_attention_must_agree():
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    with pytest.raises(ValueError, match="2 vectors"):
        MakeClosedLoopDiagram(scenario, perception=Perception(),
                              attention_model=load_attention(ROOT / "attention" / "pour_brown.pt"),
                              policy=_policy(2))
