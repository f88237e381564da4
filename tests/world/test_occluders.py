"""The proposer's training scenes stand label-printed cartons in front of
objects (random_scenes occluders), and a scenario can ask for one clutter
kind by name."""

from __future__ import annotations

import numpy as np
import pytest

from drake_objattn.world import shapes


def test_product_box_is_a_tall_thin_printed_solid():
    box = shapes.make_clutter(np.random.default_rng(3), name="carton", kind="product_box")
    width, depth, height = box.params["size"]
    assert 0.08 <= width <= 0.20 and 0.03 <= depth <= 0.08 and 0.06 <= height <= 0.26
    assert box.family == "clutter" and len(box.collision) == 1
    lo, hi = box.visual.bounds
    np.testing.assert_allclose(hi - lo, [width, depth, height], atol=1e-9)
    assert lo[2] == pytest.approx(0.0, abs=1e-12)
    # The label collage: many colours, not a flat fill.
    assert box.texture.shape == (256, 256, 3)
    assert len(np.unique(box.texture.reshape(-1, 3), axis=0)) > 20


def test_a_random_clutter_draw_never_makes_a_named_kind():
    kinds = {shapes.make_clutter(np.random.default_rng(s)).params["kind"] for s in range(60)}
    assert not kinds & set(shapes.NAMED_CLUTTER_KINDS)
    with pytest.raises(ValueError, match="clutter kind='crate'"):
        shapes.make_clutter(np.random.default_rng(0), kind="crate")


def test_scenario_clutter_variant_is_checked():
    from drake_objattn.scenario import load_scenario

    text = ("held: {kind: none}\nobjects:\n  - {name: c, kind: clutter, variant: %s, "
            "role: clutter, xy_yaw: [0.75, -0.1, 0]}\n")
    assert load_scenario(text=text % "product_box").objects[0].variant == "product_box"
    with pytest.raises(ValueError, match=r"objects\[0\]\.variant.*'crate' is not a clutter kind"):
        load_scenario(text=text % "crate")


def test_an_occluding_carton_stands_between_its_object_and_the_camera():
    from drake_objattn.pretraining.scene_renderer import RandomSceneRenderer
    from drake_objattn.world.random_scenes import SceneSetConfig

    renderer = RandomSceneRenderer(SceneSetConfig(seed=0, occluder_pool=3, occluder_prob=1.0,
                                                  task_objects=True, objects_min=1,
                                                  objects_max=3), 0)
    camera = renderer.camera_pose[:2, 3]
    rng = np.random.default_rng(7)
    chosen = renderer._task[:1] + renderer._clutter[:2]
    placed = renderer._place(chosen, rng)
    victim = chosen[0]
    out = renderer._occlude(placed, chosen, rng)
    cartons = [n for n in out if n.startswith("occluder")]
    assert len(cartons) == 1 and victim.name in out
    carton_xy = np.array(out[cartons[0]][:2])
    victim_xy = np.array(out[victim.name][:2])
    # Nearer the camera than the object, and no farther sideways than its half width.
    assert np.linalg.norm(camera - carton_xy) < np.linalg.norm(camera - victim_xy)
    width, depth, _ = renderer._carton_size(next(o for o in renderer._occluders
                                                 if o.name == cartons[0]))
    toward = (camera - victim_xy) / np.linalg.norm(camera - victim_xy)
    offset = carton_xy - victim_xy
    assert abs(offset @ np.array([-toward[1], toward[0]])) <= 0.5 * width + 1e-9
    assert offset @ toward >= victim.origin_radius + depth / 2


def test_the_carton_hides_part_of_its_object():
    """The same layout rendered with and without its carton: the object
    behind loses visible pixels, and its box shrinks to what is seen."""
    from drake_objattn.pretraining.scene_renderer import RandomSceneRenderer
    from drake_objattn.world.random_scenes import SceneSetConfig

    renderer = RandomSceneRenderer(SceneSetConfig(seed=0, occluder_pool=3, occluder_prob=1.0,
                                                  task_objects=True), 0)
    mug = next(o for o in renderer._task if o.kind == "mug")
    rng = np.random.default_rng(11)
    placed = {mug.name: (0.75, -0.10, 0.3)}
    with_carton = renderer._occlude(placed, [mug], rng)
    bare = renderer.render_layout(placed)
    seen = dict(zip(bare.families, bare.pixels))
    frame = renderer.render_layout(with_carton)
    behind = dict(zip(frame.families, frame.pixels))
    assert "clutter" in behind  # the carton itself is a clutter box
    assert behind.get("mug", 0) < 0.8 * seen["mug"]


def test_eval_proposals_with_occluders_scores_its_own_scene_set(tmp_path):
    """`eval-proposals --occluders` renders a separate held-out set (its own
    cache folder) and says so in its JSON."""
    from drake_objattn.pretraining.eval_proposals import evaluate_proposals
    from drake_objattn.resources import region_proposer_path

    out = evaluate_proposals(weights=region_proposer_path(), data_dir=tmp_path, num_worlds=1,
                             frames_per_world=2, progress=False, occluders=True)
    assert out["occluders"] is True and out["frames"] == 2
    folders = [p.name for p in tmp_path.iterdir()]
    plain = evaluate_proposals(weights=region_proposer_path(), data_dir=tmp_path, num_worlds=1,
                               frames_per_world=2, progress=False)
    assert plain["occluders"] is False
    assert len(list(tmp_path.iterdir())) == len(folders) + 1  # a second, plain scene set
