"""Table layouts: objects never overlap, and a layout that runs out of room
is drawn again from the seed instead of aborting."""

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from drake_objattn.scenario import load_scenario
from drake_objattn.world import scene

TIGHT = """
random_seed: {seed}
held: {{kind: none}}
objects:
  - {{name: a, kind: mug, variant: brown, region: {{low: [0.6, -0.1, 0], high: [{x1}, 0.1, 0]}}}}
  - {{name: b, kind: mug, variant: pink, region: {{low: [0.6, -0.1, 0], high: [{x1}, 0.1, 0]}}}}
  - {{name: c, kind: mug, variant: white, region: {{low: [0.6, -0.1, 0], high: [{x1}, 0.1, 0]}}}}
"""


def _plant():
    plant, _ = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.0)
    return plant


def _world(seed, x1=0.78):
    plant = _plant()
    return scene.add_world(plant, load_scenario(text=TIGHT.format(seed=seed, x1=x1)))


def _first_layout_fails(seed) -> bool:
    """Replays add_world's stream up to the first layout draw."""
    scenario = load_scenario(text=TIGHT.format(seed=seed, x1=0.78))
    rng = np.random.default_rng(seed)
    plant = _plant()
    scene.add_pr2(plant, scenario.pr2)
    top = scene.add_table(plant, scenario, rng)
    try:
        scene._draw_layout(scenario, rng, top)
    except scene.NoFreeSpotError:
        return True
    return False


def test_a_crowded_region_is_redrawn_not_aborted_and_nothing_overlaps():
    seeds = [s for s in range(12) if _first_layout_fails(s)]
    assert seeds, "no seed exercised the redraw; make the region tighter"
    for seed in seeds[:3]:
        world = _world(seed)
        objs = [world.objects[n] for n in "abc"]
        for i in range(3):
            for j in range(i + 1, 3):
                ci = objs[i].X_WO.translation()[:2]
                cj = objs[j].X_WO.translation()[:2]
                # footprint circles (centred on the footprint centre) keep the gap
                gap = np.linalg.norm(ci - cj) - objs[i].radius - objs[j].radius
                assert gap >= scene.PLACEMENT_GAP - 0.03, (seed, i, j, gap)


def test_the_redrawn_layout_is_a_function_of_the_seed():
    seed = next(s for s in range(12) if _first_layout_fails(s))
    a, b = _world(seed), _world(seed)
    for name in "abc":
        np.testing.assert_array_equal(a.objects[name].X_WO.GetAsMatrix4(),
                                      b.objects[name].X_WO.GetAsMatrix4())


def test_a_region_no_layout_fits_names_the_object_and_the_seed():
    with pytest.raises(ValueError, match=r"object '[bc]': no free spot.*random_seed 3"):
        _world(3, x1=0.601)
