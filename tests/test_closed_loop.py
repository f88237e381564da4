"""The closed-loop diagram wires camera -> perception -> attention -> policy
-> torque output -> PR2 and runs."""

import numpy as np
import pytest
import torch
from pydrake.systems.analysis import Simulator

from drake_objattn.closed_loop import MakeClosedLoopDiagram
from drake_objattn.attention.model import load_attention
from drake_objattn.attention.pipeline import perception_for
from drake_objattn.gps.policy_net import PolicyConfig, PolicyNet
from drake_objattn.scenario import load_scenario
from drake_objattn.perception.boxes import box_iou_np
from drake_objattn.perception.loaded_models import Perception
from drake_objattn.systems.task_attention import nu_from_vector
from drake_objattn.perception.boxes import gt_boxes_from_label

from conftest import DIAGRAMS, ROOT


def _policy(m):
    policy = PolicyNet(PolicyConfig(num_vectors=m), generator=torch.Generator().manual_seed(0))
    policy.set_normalization(np.zeros(20 + 4 * m), np.ones(20 + 4 * m), np.full(7, 0.05))
    return policy


def test_closed_loop_runs_with_the_attention_on_the_mug():
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    attention = load_attention(ROOT / "attention" / "pour_brown.pt")
    loop = MakeClosedLoopDiagram(scenario, perception=perception_for(attention),
                                 attention_model=attention, policy=_policy(1))
    names = {s.get_name() for s in loop.diagram.GetSystems()}
    assert {"camera", "region_proposer", "object_featurizer", "task_attention", "policy",
            "torque_output", "robot_features", "plant"} <= names
    simulator = Simulator(loop.diagram)
    simulator.AdvanceTo(0.3)
    context = simulator.get_context()
    assert loop.diagram.GetOutputPort("policy.terminated").Eval(context)[0] == 0.0
    nu = nu_from_vector(loop.diagram.GetOutputPort("attention.nu").Eval(context), 1)[0]
    assert 0.0 <= nu[0] < nu[2] <= 1.0 and 0.0 <= nu[1] < nu[3] <= 1.0 and nu[4] > 0.5
    # The attended box is the mug's: IoU >= 0.5 (as eval-attention scores it)
    # with the box of the mug's visible pixels in the camera's label image.
    label = np.asarray(loop.diagram.GetOutputPort("camera.label_image").Eval(context).data)[..., 0]
    objects = loop.station.world.objects
    gt = gt_boxes_from_label(label, objects)["mug"]
    assert not np.isnan(gt).any()
    w, h = scenario.camera.width, scenario.camera.height
    box = nu[:4] * np.array([w, h, w, h])
    iou = box_iou_np(box[None].astype(float), gt[None].astype(float))[0, 0]
    assert iou >= 0.5, (box, gt, iou)
    applied = loop.diagram.GetOutputPort("pr2.actuation_applied").Eval(context)
    assert np.all(np.abs(applied) <= 0.05 + 1e-9) and np.any(applied != 0)


def test_no_vision_policy_runs_without_perception():
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    policy = _policy(0)
    loop = MakeClosedLoopDiagram(scenario, perception=None, attention_model=None, policy=policy)
    names = {s.get_name() for s in loop.diagram.GetSystems()}
    assert not names & {"camera_perception", "region_proposer", "object_featurizer",
                        "task_attention"}
    assert loop.attention is None
    assert not loop.diagram.HasOutputPort("attention.nu")
    simulator = Simulator(loop.diagram)
    context = simulator.get_mutable_context()
    features_system = loop.diagram.GetSubsystemByName("robot_features")
    features_port = features_system.get_robot_features_output_port()
    # The policy ticks at 4 ms and 54 ms (the plant steps every 5 ms); its
    # 54 ms update reads the state just before that event.
    simulator.AdvanceTo(0.054)
    features = features_port.Eval(features_system.GetMyContextFromRoot(context)).copy()
    np.testing.assert_allclose(features[:14], loop.diagram.GetOutputPort("pr2.state").Eval(context),
                               atol=1e-12)
    simulator.AdvanceTo(0.06)
    x = loop.diagram.GetOutputPort("pr2.state").Eval(context)
    applied = loop.diagram.GetOutputPort("pr2.actuation_applied").Eval(context)
    assert loop.diagram.GetOutputPort("policy.terminated").Eval(context)[0] == 0.0
    assert np.any(applied != 0) and np.all(np.abs(applied) <= 0.05 + 1e-9)
    # The held torque is the network's answer to those features (no nu).
    np.testing.assert_allclose(applied, policy.act(features, np.zeros((0, 4))), rtol=1e-5,
                               atol=1e-9)
    assert np.abs(x[7:]).max() > 0  # and the arm is moving


def test_policy_and_attention_must_agree():
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    with pytest.raises(ValueError, match="2 vectors"):
        MakeClosedLoopDiagram(scenario, perception=Perception(),
                              attention_model=load_attention(ROOT / "attention" / "pour_brown.pt"),
                              policy=_policy(2))


def test_perception_must_compute_the_f_o_the_attention_was_trained_on():
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    attention = load_attention(ROOT / "attention" / "pour_brown.pt")
    assert attention.extra["featurizer"]["mode"] == "context"
    with pytest.raises(ValueError, match=r"trained on f\(o\).*'context'.*computes.*'shared'"):
        MakeClosedLoopDiagram(scenario, perception=Perception(), attention_model=attention,
                              policy=_policy(1))


def test_perception_stops_once_nu_is_latched_and_nu_is_the_first_frames():
    """The closed loop's camera renders on demand: the CameraSampler holds the
    t = 0 frame, the RegionProposer latches on it (its hypotheses are not
    empty), and no later frame is sampled; nu is the attention of that frame
    as a discrete camera would have given it."""
    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.simulate import render_depth, render_now

    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    attention = load_attention(ROOT / "attention" / "pour_brown.pt")
    perception = perception_for(attention)
    loop = MakeClosedLoopDiagram(scenario, perception=perception, attention_model=attention,
                                 policy=_policy(1))
    sampler = loop.diagram.GetSubsystemByName("camera_sampler")
    proposer = loop.diagram.GetSubsystemByName("region_proposer")
    simulator = Simulator(loop.diagram)
    simulator.Initialize()
    context = simulator.get_context()
    simulator.AdvanceTo(0.45)  # frames at 0, 0.1, ..., 0.4
    held = np.array(sampler.color_image_output_port().Eval(
        sampler.GetMyContextFromRoot(context)).data[..., :3])
    latched = proposer.get_latched_output_port().Eval(proposer.GetMyContextFromRoot(context))[0]
    assert latched == 1.0
    # The backbone ran on the first frame only (its maps are stamped 1 ms after it).
    maps = proposer.get_backbone_maps_output_port().Eval(proposer.GetMyContextFromRoot(context))
    assert maps.time == pytest.approx(0.001)
    # The frame of the initial state, as the discrete camera of the world renders it.
    station = MakeObjAttnDiagram(scenario)
    context0 = station.diagram.CreateDefaultContext()
    rgb0, _ = render_now(station, context0)
    np.testing.assert_array_equal(held, rgb0)
    # The shipped attention reads depth: the sampler holds the first depth image too.
    assert perception.uses_depth
    depth0 = render_depth(station, context0)
    held_depth = np.array(sampler.depth_image_output_port().Eval(
        sampler.GetMyContextFromRoot(context)).data[..., 0])
    np.testing.assert_array_equal(held_depth, depth0)
    expected, _ = loop.attention.attend(perception.hypotheses(rgb0, depth0))
    nu = nu_from_vector(loop.diagram.GetOutputPort("attention.nu").Eval(context), 1)
    np.testing.assert_allclose(nu, expected, atol=1e-6)


def test_camera_sampler_samples_every_tick_without_hold_and_stops_with_it():
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_objattn.diagram import AddObjAttnWorld
    from drake_objattn.systems.camera_sampler import CameraSampler

    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    calls = {"n": 0}

    class Counting(CameraSampler):
        def _update(self, context, state):
            held = self._hold.HasValue(context) and self._hold.Eval(context)[0] > 0.5
            calls["n"] += 0 if held else 1
            super()._update(context, state)

    for hold, expected in ((None, 4), (1.0, 0)):
        calls["n"] = 0
        builder = DiagramBuilder()
        parts = AddObjAttnWorld(builder, scenario, camera="on_demand")
        sampler = builder.AddSystem(Counting(width=scenario.camera.width,
                                             height=scenario.camera.height, period=0.1))
        builder.Connect(parts.camera.color_image_output_port(), sampler.get_rgb_image_input_port())
        if hold is not None:
            source = builder.AddSystem(ConstantVectorSource([hold]))
            builder.Connect(source.get_output_port(), sampler.get_hold_input_port())
        builder.ExportInput(parts.actuation_input)
        diagram = builder.Build()
        simulator = Simulator(diagram)
        diagram.get_input_port(0).FixValue(simulator.get_mutable_context(), np.zeros(7))
        simulator.AdvanceTo(0.35)  # ticks at 0, 0.1, 0.2, 0.3
        assert calls["n"] == expected, hold


def test_lazy_perception_gives_the_same_rollout_as_the_loop_as_first_built():
    """lazy_perception (on-demand camera, perception stopped once nu is
    latched) changes no result: the same nu and bit-identical plant states."""
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    attention = load_attention(ROOT / "attention" / "pour_brown.pt")
    perception = perception_for(attention)
    out = {}
    for lazy in (True, False):
        loop = MakeClosedLoopDiagram(scenario, perception=perception, attention_model=attention,
                                     policy=_policy(1), lazy_perception=lazy)
        simulator = Simulator(loop.diagram)
        simulator.AdvanceTo(0.6)
        context = simulator.get_context()
        out[lazy] = (np.array(loop.diagram.GetOutputPort("plant.state").Eval(context)),
                     np.array(loop.diagram.GetOutputPort("attention.nu").Eval(context)))
    np.testing.assert_array_equal(out[True][1], out[False][1])
    np.testing.assert_array_equal(out[True][0], out[False][0])
    assert np.abs(out[True][0]).max() > 0
