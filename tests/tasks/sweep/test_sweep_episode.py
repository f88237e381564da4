"""The sweep evaluation's layouts with distractors and a fruit drawn from
variant_choices (tasks/evaluate_sweep.sweep_episode): each layout draws its
own fruit from its own seed, the other objects only with --redraw_layout, and
the draw does not depend on how many layouts follow."""

from conftest import DIAGRAMS
from drake_objattn.scenario import load_scenario
from drake_objattn.tasks.evaluate_sweep import sweep_episode
from drake_objattn.tasks.pour.conditions import layout_seed
from drake_objattn.tasks.sweep.conditions import heldout_poses
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from drake_objattn.world.scene import add_world


def _episodes(scenario, n, *, redraw_layout, split="heldout"):
    poses = heldout_poses(scenario, n, split=split)
    return [sweep_episode(scenario, p, k, split=split, redraw_layout=redraw_layout)
            for k, p in enumerate(poses)]


def test_each_layout_draws_lemon_or_lime_from_its_own_seed():
    scenario = load_scenario(filename=DIAGRAMS / "eval_sweep_citrus_distractors.yaml")
    episodes = _episodes(scenario, 16, redraw_layout=True)
    variants = [v for _, v in episodes]
    assert set(variants) == {"lemon", "lime"}
    for out, variant in episodes:
        fruit = next(p for p in out.objects if p.name == "fruit")
        assert fruit.variant == variant and fruit.variant_choices == []
        assert fruit.region is None and len(fruit.xy_yaw) == 3
    # the first 4 layouts are the same whether 4 or 16 are asked for
    assert [v for _, v in _episodes(scenario, 4, redraw_layout=True)] == variants[:4]
    # the same draws without --redraw_layout: only the distractors' seed differs
    plain = _episodes(scenario, 16, redraw_layout=False)
    assert [v for _, v in plain] == variants
    assert {out.random_seed for out, _ in plain} == {scenario.random_seed}
    assert [out.random_seed for out, _ in episodes] == [
        layout_seed(scenario.random_seed, k) for k in range(16)]


def _placed_xy(scenario) -> dict:
    """{object name: (x, y)} of the scene the scenario builds."""
    plant, _ = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.0)
    world = add_world(plant, scenario)
    return {name: tuple(round(float(v), 6) for v in o.X_WO.translation()[:2])
            for name, o in world.objects.items()}


def test_redrawn_layouts_move_the_distractors_and_keep_the_targets():
    scenario = load_scenario(filename=DIAGRAMS / "eval_sweep_citrus_cups.yaml")
    episodes = _episodes(scenario, 3, redraw_layout=True)
    layouts = [_placed_xy(out) for out, _ in episodes]
    for (out, _), layout in zip(episodes, layouts):
        fruit = next(p for p in out.objects if p.name == "fruit")
        assert layout["fruit"] == tuple(round(v, 6) for v in fruit.xy_yaw[:2])
    cups = [layout["orange_cup"] for layout in layouts]
    assert len(set(cups)) == 3, cups
    plain = [_placed_xy(out) for out, _ in _episodes(scenario, 3, redraw_layout=False)]
    assert len({layout["orange_cup"] for layout in plain}) == 1
