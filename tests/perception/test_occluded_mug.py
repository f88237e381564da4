"""The mug behind the cereal box: held-out position 15 of
diagrams/pour_foreign_clutter.yaml, where the robosuite cereal box hides the
brown mug's lower part. Colour alone leaves no proposal on the mug; with the
shipped attention file's depth occlusion the attention's argmax is on it."""

import dataclasses

from drake_objattn.tasks.evaluate_attention import scene_frame
from drake_objattn.attention.model import load_attention
from drake_objattn.attention.pipeline import perception_config_for
from drake_objattn.perception.boxes import box_iou_np, label_box
from drake_objattn.scenario import load_scenario
from drake_objattn.perception.loaded_models import Perception
from drake_objattn.tasks.pour.conditions import (
    condition_scenario,
    heldout_positions,
    target_container,
)

from conftest import DIAGRAMS, ROOT, require_foreign_meshes


def test_depth_finds_the_mug_that_colour_alone_loses():
    require_foreign_meshes()
    base = load_scenario(filename=DIAGRAMS / "pour_foreign_clutter.yaml")
    scenario = condition_scenario(base, heldout_positions(base, 16)[15], mug_variant="brown")
    attention = load_attention(ROOT / "attention" / "pour_brown.pt")
    assert attention.config.depth_occlusion
    config = perception_config_for(attention)
    colour = Perception(dataclasses.replace(config, depth_gap=0.0, occluder_margin=0.0))
    depth = Perception(config)
    results = {}
    for name, perception in (("colour", colour), ("depth", depth)):
        _, label, station, hypotheses = scene_frame(scenario, perception)
        mug = station.world.objects[target_container(scenario).name]
        gt = label_box(label, int(mug.body.index()), min_pixels=10)
        iou = box_iou_np(hypotheses.boxes, gt[None])[:, 0]
        _, _, index, _ = attention.hard_attention(hypotheses.features,
                                                  hypotheses.normalized_boxes(),
                                                  hypotheses.scores)
        results[name] = (float(iou.max()), float(iou[int(index[0])]))
    # Colour alone: no proposal covers the mug, so the argmax is elsewhere.
    assert results["colour"][0] < 0.5, results
    # Depth: the mug's box survives NMS and the part rule, and W takes it.
    assert results["depth"][1] >= 0.5, results
