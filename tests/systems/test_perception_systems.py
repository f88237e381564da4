"""RegionProposer and ObjectFeaturizer: port contracts, sample-and-hold, and
behaviour on fixed rendered frames (the shipped proposer weights)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

from drake_objattn.diagram import MakeObjAttnDiagram
from drake_objattn.pretraining.eval_proposals import box_iou_np
from drake_objattn.scenario import load_scenario
from drake_objattn.simulate import render_depth, render_now
from drake_objattn.systems.object_featurizer import ObjectFeaturizer
from drake_objattn.perception.loaded_models import Perception, PerceptionConfig
from drake_objattn.systems.region_proposer import RegionProposer
from drake_objattn.perception.hypotheses import ObjectHypotheses

from conftest import DIAGRAMS

W, H, PERIOD = 320, 240, 0.1


@pytest.fixture(scope="module")
def perception():
    return Perception()


@pytest.fixture(scope="module")
def pour_frame():
    station = MakeObjAttnDiagram(load_scenario(filename=DIAGRAMS / "pour.yaml"))
    rgb, label = render_now(station, station.diagram.CreateDefaultContext())
    ys, xs = np.nonzero(label == int(station.world.objects["mug"].body.index()))
    return rgb, np.array([[xs.min(), ys.min(), xs.max() + 1, ys.max() + 1]], np.float32)


def _image(rgb):
    image = ImageRgba8U(W, H)
    image.mutable_data[..., :3] = rgb
    image.mutable_data[..., 3] = 255
    return image


def _depth_image(depth):
    image = ImageDepth32F(W, H)
    image.mutable_data[..., 0] = depth
    return image


def _pipeline(perception, rgb, *, latch=False, depth=None):
    """proposer -> featurizer with the rgb frame fixed on both inputs (and
    `depth` on the proposer's depth input, when given)."""
    builder = DiagramBuilder()
    proposer = builder.AddNamedSystem("proposer", RegionProposer(
        perception=perception, width=W, height=H, period=PERIOD))
    featurizer = builder.AddNamedSystem("featurizer", ObjectFeaturizer(
        perception=perception, width=W, height=H, period=PERIOD, latch=latch))
    builder.Connect(proposer.get_object_hypotheses_output_port(),
                    featurizer.get_object_hypotheses_input_port())
    builder.Connect(proposer.get_backbone_maps_output_port(),
                    featurizer.get_backbone_maps_input_port())
    builder.ExportInput(proposer.get_rgb_image_input_port(), "rgb_for_proposer")
    builder.ExportInput(featurizer.get_rgb_image_input_port(), "rgb_for_featurizer")
    builder.ExportOutput(featurizer.get_object_hypotheses_output_port(), "object_hypotheses")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    for name in ("rgb_for_proposer", "rgb_for_featurizer"):
        diagram.GetInputPort(name).FixValue(context, _image(rgb))
    if depth is not None:
        proposer.get_depth_image_input_port().FixValue(
            proposer.GetMyMutableContextFromRoot(context), _depth_image(depth))
    return diagram, simulator


def test_region_proposer_contract(perception):
    system = RegionProposer(perception=perception, width=W, height=H, period=PERIOD)
    assert system.get_rgb_image_input_port().get_name() == "rgb_image"
    assert system.get_depth_image_input_port().get_name() == "depth_image"
    assert system.get_object_hypotheses_output_port().get_name() == "object_hypotheses"
    assert system.get_backbone_maps_output_port().get_name() == "backbone_maps"
    assert not system.HasAnyDirectFeedthrough()
    assert system.num_abstract_states() == 2
    context = system.CreateDefaultContext()
    initial = system.get_object_hypotheses_output_port().Eval(context)
    assert isinstance(initial, ObjectHypotheses) and len(initial) == 0


def test_object_featurizer_contract(perception):
    system = ObjectFeaturizer(perception=perception, width=W, height=H, period=PERIOD)
    names = [system.get_input_port(i).get_name() for i in range(system.num_input_ports())]
    assert names == ["rgb_image", "object_hypotheses", "backbone_maps"]
    assert not system.HasAnyDirectFeedthrough()
    out = system.get_object_hypotheses_output_port().Eval(system.CreateDefaultContext())
    assert out.features.shape == (0, perception.feature_dim)


def test_pipeline_finds_the_mug_with_unit_features(perception, pour_frame):
    rgb, mug_box = pour_frame
    diagram, simulator = _pipeline(perception, rgb)
    port = diagram.GetOutputPort("object_hypotheses")
    simulator.AdvanceTo(0.5 * 1e-3)
    assert len(port.Eval(simulator.get_context())) == 0  # nothing before the first tick
    simulator.AdvanceTo(3e-3)  # camera tick 0, proposer at +1 ms, featurizer at +2 ms
    hypotheses = port.Eval(simulator.get_context())
    assert 1 <= len(hypotheses) <= 30
    assert box_iou_np(mug_box, hypotheses.boxes).max() >= 0.5
    np.testing.assert_allclose(np.linalg.norm(hypotheses.features, axis=1), 1.0, atol=1e-5)
    assert hypotheses.features.shape[1] == perception.feature_dim
    assert np.all(np.diff(hypotheses.scores) <= 0)


def test_latched_featurizer_holds_the_first_frame_with_hypotheses(perception, pour_frame):
    rgb, _ = pour_frame
    station = MakeObjAttnDiagram(load_scenario(text="held: {kind: none}"))
    empty, _ = render_now(station, station.diagram.CreateDefaultContext())
    for latch, expect_held in ((True, True), (False, False)):
        diagram, simulator = _pipeline(perception, rgb, latch=latch)
        port = diagram.GetOutputPort("object_hypotheses")
        simulator.AdvanceTo(3e-3)
        first = port.Eval(simulator.get_context())
        assert len(first) >= 1
        # the table empties: a latched featurizer keeps the mug frame's f(o)
        context = simulator.get_mutable_context()
        for name in ("rgb_for_proposer", "rgb_for_featurizer"):
            diagram.GetInputPort(name).FixValue(context, _image(empty))
        simulator.AdvanceTo(PERIOD + 3e-3)
        later = port.Eval(simulator.get_context())
        if expect_held:
            np.testing.assert_array_equal(later.boxes, first.boxes)
            np.testing.assert_array_equal(later.features, first.features)
        else:
            assert len(later) == 0


def test_copies_of_the_state_share_the_hypotheses_and_maps(perception, pour_frame):
    """Values never changed once made: Drake's copies of the abstract state
    (a Context clone, the copy at every unrestricted update) share them."""
    rgb, _ = pour_frame
    diagram, simulator = _pipeline(perception, rgb, latch=True)
    simulator.AdvanceTo(3e-3)
    context = simulator.get_context()
    clone = context.Clone()
    held = {}
    for name in ("proposer", "featurizer"):
        system = diagram.GetSubsystemByName(name)
        mine, its = (system.GetMyContextFromRoot(c) for c in (context, clone))
        for i in range(system.num_abstract_states()):
            value = mine.get_abstract_state(i).get_value()
            assert its.get_abstract_state(i).get_value() is value
            held[name, i] = value
    assert len(held[("featurizer", 0)]) >= 1
    simulator.AdvanceTo(2 * PERIOD + 3e-3)  # two more ticks, the featurizer latched
    featurizer = diagram.GetSubsystemByName("featurizer")
    later = featurizer.GetMyContextFromRoot(simulator.get_context())
    assert later.get_abstract_state(0).get_value() is held[("featurizer", 0)]


def test_empty_table_gives_no_hypotheses(perception):
    station = MakeObjAttnDiagram(load_scenario(text="held: {kind: none}"))
    rgb, _ = render_now(station, station.diagram.CreateDefaultContext())
    diagram, simulator = _pipeline(perception, rgb)
    simulator.AdvanceTo(3e-3)
    hypotheses = diagram.GetOutputPort("object_hypotheses").Eval(simulator.get_context())
    assert len(hypotheses) == 0
    assert hypotheses.features.shape == (0, perception.feature_dim)


def test_wrong_image_size_is_named(perception):
    system = RegionProposer(perception=perception, width=W, height=H, period=PERIOD)
    simulator = Simulator(system)
    system.get_rgb_image_input_port().FixValue(simulator.get_mutable_context(),
                                               ImageRgba8U(64, 48))
    with pytest.raises(Exception, match="64x48.*320x240"):
        simulator.AdvanceTo(3e-3)


def test_missing_or_corrupt_proposer_weights_are_named(tmp_path):
    from drake_objattn.perception.loaded_models import PerceptionConfig

    with pytest.raises(FileNotFoundError, match="nowhere.pt"):
        Perception(PerceptionConfig(proposer_weights=str(tmp_path / "nowhere.pt")))
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"\x80\x02not a torch file")
    with pytest.raises(ValueError, match="corrupt.pt"):
        Perception(PerceptionConfig(proposer_weights=str(corrupt)))


@pytest.fixture(scope="module")
def depth_perception():
    """Colour proposals with the depth gate (shared f(o): no occluder masking)."""
    return Perception(PerceptionConfig(depth_gap=0.05, nms_iou=0.5))


@pytest.fixture(scope="module")
def pour_rgbd():
    station = MakeObjAttnDiagram(load_scenario(filename=DIAGRAMS / "pour.yaml"))
    context = station.diagram.CreateDefaultContext()
    rgb, label = render_now(station, context)
    ys, xs = np.nonzero(label == int(station.world.objects["mug"].body.index()))
    box = np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], np.float32)
    return rgb, render_depth(station, context), box


def test_a_perception_that_reads_depth_says_when_it_has_none(perception, depth_perception,
                                                             pour_rgbd):
    rgb, _, _ = pour_rgbd
    assert depth_perception.uses_depth and not perception.uses_depth
    with pytest.raises(ValueError, match="uses depth .* but no depth image was given"):
        depth_perception.propose(depth_perception.backbone_maps(rgb), (W, H))
    diagram, simulator = _pipeline(depth_perception, rgb)
    with pytest.raises(Exception, match="depth_image input is not connected"):
        simulator.AdvanceTo(3e-3)
    system = RegionProposer(perception=depth_perception, width=W, height=H, period=PERIOD)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    system.get_rgb_image_input_port().FixValue(context, _image(rgb))
    system.get_depth_image_input_port().FixValue(context, ImageDepth32F(64, 48))
    with pytest.raises(Exception, match="depth_image is 64x48, expected 320x240"):
        simulator.AdvanceTo(3e-3)


def test_the_depth_port_gives_the_proposals_of_the_frame_and_its_depth(depth_perception,
                                                                       pour_rgbd):
    rgb, depth, mug_box = pour_rgbd
    diagram, simulator = _pipeline(depth_perception, rgb, depth=depth)
    simulator.AdvanceTo(3e-3)
    got = diagram.GetOutputPort("object_hypotheses").Eval(simulator.get_context())
    want = depth_perception.hypotheses(rgb, depth)
    np.testing.assert_array_equal(got.boxes, want.boxes)
    np.testing.assert_allclose(got.features, want.features, atol=1e-6)
    assert box_iou_np(mug_box[None], got.boxes).max() >= 0.5


def test_occluders_are_greyed_out_of_the_crop_of_the_box_behind_them(pour_rgbd):
    """Context f(o) with an occluder margin: a box with nearer pixels in its
    crop gets another feature, a box with none the colour-only one."""
    from drake_objattn.attention.model import load_attention
    from drake_objattn.attention.pipeline import perception_for
    from conftest import ROOT

    rgb, depth, mug_box = pour_rgbd
    perception = perception_for(load_attention(ROOT / "attention" / "pour_brown.pt"))
    assert perception.config.occluder_margin > 0 and perception.config.feature_mode == "context"
    x0, y0, x1, y1 = (int(v) for v in mug_box)
    occluded = depth.copy()
    # Something close in front of the mug's lowest fifth (below the box's
    # central half, which gives the mug's near surface).
    occluded[y1 - (y1 - y0) // 5:y1, x0:x1] = 0.3
    far = np.array([5.0, 5.0, 45.0, 35.0], np.float32)  # the top-left corner, nothing in front
    boxes = np.stack([mug_box, far])
    maps = perception.backbone_maps(rgb)
    plain = perception.featurize(rgb, boxes, maps, depth)
    masked = perception.featurize(rgb, boxes, maps, occluded)
    colour_only = perception.featurizer.features(rgb, boxes)
    np.testing.assert_allclose(plain, colour_only, atol=1e-6)
    np.testing.assert_allclose(masked[1], colour_only[1], atol=1e-6)
    assert float(masked[0] @ colour_only[0]) < 0.999
