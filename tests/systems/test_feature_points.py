"""FeaturePoints: the raw-pixel baseline's LeafSystem on real rendered frames
(port contract, sample-and-hold, the latch), and in the closed loop."""

import numpy as np
import pytest
import torch
from pydrake.systems.analysis import Simulator
from pydrake.systems.sensors import ImageRgba8U

from drake_objattn.perception.raw_pixels import RawPixelNet
from drake_objattn.scenario import load_scenario
from drake_objattn.systems.feature_points import FeaturePoints
from drake_objattn.perception.loaded_models import RawPixelPerception

from conftest import DIAGRAMS


@pytest.fixture(scope="module")
def frames():
    from drake_objattn.pretraining.mug_renderer import MugRenderer

    renderer = MugRenderer(load_scenario(filename=DIAGRAMS / "pour.yaml"))
    return renderer.render(0.60, -0.28, 60.0), renderer.render(0.74, -0.10, 120.0)


@pytest.fixture(scope="module")
def perception():
    return RawPixelPerception(RawPixelNet(generator=torch.Generator().manual_seed(3)))


def _image(rgb):
    image = ImageRgba8U(rgb.shape[1], rgb.shape[0])
    image.mutable_data[..., :3] = rgb
    image.mutable_data[..., 3] = 255
    return image


def _run(perception, first, second, *, latch):
    """The system fed `first` until t = 0.15 s, then `second`, to t = 0.35 s."""
    system = FeaturePoints(perception=perception, width=320, height=240, period=0.1,
                           latch=latch)
    context = system.CreateDefaultContext()
    port = system.get_rgb_image_input_port()
    port.FixValue(context, _image(first))
    simulator = Simulator(system, context)
    simulator.AdvanceTo(0.15)
    at_first = np.array(system.get_feature_points_output_port().Eval(context))
    port.FixValue(context, _image(second))
    simulator.AdvanceTo(0.35)
    at_second = np.array(system.get_feature_points_output_port().Eval(context))
    latched = system.get_latched_output_port().Eval(context)[0]
    return at_first, at_second, latched, system


def test_contract_and_values_on_real_frames(frames, perception):
    first, second = frames
    at_first, at_second, latched, system = _run(perception, first, second, latch=False)
    assert system.num_input_ports() == 1 and system.num_output_ports() == 2
    assert at_first.shape == (64,)
    assert not system.HasDirectFeedthrough(0, 0)
    np.testing.assert_allclose(at_first, perception.feature_points(first), atol=1e-6)
    np.testing.assert_allclose(at_second, perception.feature_points(second), atol=1e-6)
    assert np.abs(at_first - at_second).max() > 1e-3  # the mug moved, the points did
    assert latched == 0.0


def test_latch_holds_the_first_frame(frames, perception):
    first, second = frames
    at_first, at_second, latched, _ = _run(perception, first, second, latch=True)
    np.testing.assert_allclose(at_first, perception.feature_points(first), atol=1e-6)
    np.testing.assert_array_equal(at_second, at_first)
    assert latched == 1.0


def test_closed_loop_feeds_the_first_frames_points_to_a_raw_pixel_policy(perception):
    """The policy's feature_points input is the head camera's first frame
    through the conv layers (the frame GPS trains on), held while the arm moves."""
    from drake_objattn.closed_loop import MakeClosedLoopDiagram
    from drake_objattn.diagram import MakeObjAttnDiagram
    from drake_objattn.gps.policy_net import PolicyConfig, PolicyNet
    from drake_objattn.tasks.pour.conditions import condition_scenario
    from drake_objattn.tasks.pour.gps import render_feature_points

    scenario = condition_scenario(load_scenario(filename=DIAGRAMS / "pour.yaml"),
                                  (0.66, -0.2, 90.0), num_almonds=0)
    policy = PolicyNet(PolicyConfig(num_vectors=0, hidden=(40, 40), feature_dim=64),
                       generator=torch.Generator().manual_seed(0))
    assert policy.config.obs_dim == 84
    loop = MakeClosedLoopDiagram(scenario, perception=perception, attention_model=None,
                                 policy=policy)
    simulator = Simulator(loop.station.diagram)
    simulator.AdvanceTo(0.3)
    context = simulator.get_context()
    held = np.array(loop.station.diagram.GetOutputPort("feature_points").Eval(context))
    station = MakeObjAttnDiagram(scenario)
    x0 = np.concatenate([scenario.pr2.right_arm_q0, np.zeros(7)])[None]
    np.testing.assert_allclose(held, render_feature_points(station, x0, perception)[0],
                               atol=1e-5)
    with pytest.raises(ValueError, match="not an attention's nu"):
        MakeClosedLoopDiagram(scenario, perception=perception, attention_model=object(),
                              policy=policy)
