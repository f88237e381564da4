"""Contact materials: the held brush carries its own friction
(families/tools.SWEEPER_FRICTION); everything else the scene's default."""

from pathlib import Path

import pytest
from pydrake.geometry import Role
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import DiagramBuilder

from drake_objattn.scenario import load_scenario
from drake_objattn.world import objects, scene, shapes
from drake_objattn.world.families.base import build
from drake_objattn.world.families.tools import SWEEPER_FRICTION
from drake_objattn.world.objects import DEFAULT_FRICTION

ROOT = Path(__file__).resolve().parents[2]


def _friction_by_body(scenario_file: Path) -> dict[str, set[tuple[float, float]]]:
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    scene.add_world(plant, load_scenario(filename=scenario_file))
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    out: dict[str, set[tuple[float, float]]] = {}
    for body_index in range(plant.num_bodies()):
        body = plant.get_body(BodyIndex(body_index))
        for geometry in plant.GetCollisionGeometriesForBody(body):
            props = inspector.GetProperties(geometry, Role.kProximity)
            mu = props.GetProperty("material", "coulomb_friction")
            out.setdefault(body.name(), set()).add(
                (mu.static_friction(), mu.dynamic_friction()))
    return out


def test_the_held_brush_has_its_friction_and_the_orange_and_dustpan_the_default():
    friction = _friction_by_body(ROOT / "diagrams" / "sweep.yaml")
    default = (DEFAULT_FRICTION.static_friction(), DEFAULT_FRICTION.dynamic_friction())
    assert friction["sweeper"] == {SWEEPER_FRICTION}
    assert friction["orange"] == {default}
    assert friction["dustpan"] == {default}
    assert SWEEPER_FRICTION != default


def test_an_object_rejects_friction_that_is_not_static_over_dynamic_over_zero():
    brush = shapes.make_sweeper()
    for bad in ((0.2, 0.3), (0.2, 0.0), (-0.1, -0.2)):
        with pytest.raises(ValueError, match="friction="):
            build(brush.name, brush.family, brush.visual, brush.rgba, brush.texture,
                         brush.collision, brush.mass, friction=bad)


def test_the_almonds_are_softer_than_the_rest_and_keep_the_default_friction():
    """Only the almonds carry a point contact stiffness (scene.ALMOND_STIFFNESS);
    every other geometry keeps Drake's default."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    world = scene.add_world(plant, load_scenario(filename=ROOT / "diagrams" / "pour.yaml"))
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    almonds = {g for body in world.almonds for g in plant.GetCollisionGeometriesForBody(body)}
    assert len(almonds) == len(world.almonds) > 0
    for geometry in inspector.GetAllGeometryIds(Role.kProximity):
        props = inspector.GetProperties(geometry, Role.kProximity)
        has = props.HasProperty("material", "point_contact_stiffness")
        assert has == (geometry in almonds), inspector.GetName(geometry)
        if has:
            assert props.GetProperty("material", "point_contact_stiffness") == scene.ALMOND_STIFFNESS
            mu = props.GetProperty("material", "coulomb_friction")
            assert mu.static_friction() == DEFAULT_FRICTION.static_friction()


def test_a_stiffness_must_be_positive():
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    almond = shapes.make_almond(name="almond")
    body = plant.AddRigidBody("almond", objects.spatial_inertia_of(almond))
    with pytest.raises(ValueError, match=r"point_stiffness=0\.0 must be > 0"):
        objects.register_procedural_geometry(plant, body, almond, point_stiffness=0.0)
