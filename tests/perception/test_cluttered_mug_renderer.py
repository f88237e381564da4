"""pretrain-rawpixels --redraw_clutter_every K (world/cluttered_mug_renderer.py):
the frames' clutter layout changes between blocks of K frames, the same
seed gives the same frames, an object the moved mug would overlap is moved
out of view, and bad values of K are refused in one line."""

import subprocess
import sys

import numpy as np
import pytest

from drake_objattn.world.cluttered_mug_renderer import (
    HIDDEN_XYZ,
    ClutteredMugRenderer,
    block_scenario,
    block_seed,
    check_redraw_every,
    condition_layout,
    is_bare_block,
)

from conftest import DIAGRAMS, ROOT


@pytest.fixture(scope="module")
def scenario():
    from drake_objattn.scenario import load_scenario

    return load_scenario(filename=DIAGRAMS / "pour_clutter_demos.yaml")


def _spot(scenario):
    region = scenario.objects[0].region
    return (np.asarray(region.low, float) + np.asarray(region.high, float)) / 2


def test_blocks_differ_and_the_same_seed_gives_the_same_frames(scenario):
    """K = 2, the mug at one spot in all 6 frames: frames of one block are
    equal, the bare block 1 and the cluttered block 2 (another layout)
    differ from block 0, and a second renderer repeats every frame."""
    spots = np.repeat(_spot(scenario)[None], 6, axis=0)
    frames = [ClutteredMugRenderer(scenario, spots, 2).render(i) for i in (0, 1, 2, 4)]
    np.testing.assert_array_equal(frames[0], frames[1])
    for other in frames[2:]:
        assert np.mean(np.any(other != frames[0], axis=-1)) > 0.01  # > 1 % of the pixels
    again = ClutteredMugRenderer(scenario, spots, 2)
    for i, frame in zip((0, 2, 4), (frames[0], frames[2], frames[3])):
        np.testing.assert_array_equal(again.render(i), frame)


def test_layouts_come_from_the_seed_and_the_block(scenario):
    spot = _spot(scenario)
    assert block_seed(12, 0) == block_seed(12, 0) != block_seed(12, 1) != block_seed(13, 1)
    assert [is_bare_block(b) for b in range(4)] == [False, True, False, True]
    cluttered, bare = block_scenario(scenario, 0, spot), block_scenario(scenario, 1, spot)
    assert cluttered.random_seed == block_seed(scenario.random_seed, 0)
    assert [p.name for p in cluttered.objects] == ["mug", "apple", "purple_cup"]
    assert cluttered.clutter.count_max == scenario.clutter.count_max
    assert [p.name for p in bare.objects] == ["mug"] and bare.clutter.count_max == 0
    assert cluttered.held.num_almonds == 0 and cluttered.objects[0].region is None
    assert [p.name for p in scenario.objects] == ["mug", "apple", "purple_cup"]  # untouched
    # The GPS conditions' own layouts (train-policy --redraw_layout): another stream.
    c0, c1 = condition_layout(cluttered, 12, 0), condition_layout(cluttered, 12, 1)
    assert c0.random_seed not in (cluttered.random_seed, c1.random_seed)
    assert len(c0.objects) == 3 and [p.name for p in c1.objects] == ["mug"]


def test_an_object_the_mug_would_overlap_leaves_the_view(scenario):
    spots = np.repeat(_spot(scenario)[None], 2, axis=0)
    renderer = ClutteredMugRenderer(scenario, spots, 2)
    renderer.render(0)
    other = renderer.others[0]  # the apple: the mug is moved onto it
    x, y = other.X_WO.translation()[:2]
    renderer.spots[1, :2] = (x, y)
    renderer.render(1)
    plant, context = renderer.station.plant, renderer.plant_context
    np.testing.assert_allclose(plant.EvalBodyPoseInWorld(context, other.body).translation(),
                               HIDDEN_XYZ)
    renderer.render(0)  # the mug back at its spot: the apple back at its own
    np.testing.assert_allclose(plant.EvalBodyPoseInWorld(context, other.body).translation(),
                               other.X_WO.translation())


@pytest.mark.parametrize("bad", [0, -3, 1.5, True])
def test_bad_k_is_refused(bad):
    from drake_objattn.perception.pretrain_raw_pixels import RawPretrainConfig

    with pytest.raises(ValueError, match=r"^--redraw_clutter_every .* must be a whole number"):
        check_redraw_every(bad)
    if bad != 0:  # 0 is the config's "one world" default
        with pytest.raises(ValueError, match="--redraw_clutter_every"):
            RawPretrainConfig(redraw_clutter_every=bad)
    assert check_redraw_every(10) == 10


@pytest.mark.parametrize("text, message", [
    ("0", "0 must be >= 1 (frames per clutter layout)"), ("two", "'two' is not an integer")])
def test_cli_refuses_a_bad_k_in_one_line(tmp_path, text, message):
    proc = subprocess.run(
        [sys.executable, "-m", "drake_objattn.cli", "pretrain-rawpixels",
         "--redraw_clutter_every", text, "--out", str(tmp_path / "r.pt")],
        cwd=ROOT, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert proc.returncode == 2
    errors = [line for line in proc.stderr.splitlines() if "error:" in line]
    assert errors == ["objattn pretrain-rawpixels: error: argument --redraw_clutter_every: "
                      + message]
    assert not (tmp_path / "r.pt").exists()


def test_train_policy_redraw_layout_is_for_the_pour(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "drake_objattn.cli", "train-policy", "--task", "sweep",
         "--no_vision", "--redraw_layout", "--out", str(tmp_path / "p.pt")],
        cwd=ROOT, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "objattn train-policy: error: --redraw_layout: the conditions' own layouts are for "
        "--task pour, not sweep"]
    assert not list(tmp_path.iterdir())
