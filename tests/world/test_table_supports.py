"""A vessel stands on the table on its base cylinder and every
SUPPORT_STRIDE-th wall box (families/vessels.py); its other wall boxes are
filtered against the table only (world/scene.filter_table_contacts)."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_objattn.diagram import AddObjAttnWorld
from drake_objattn.scenario import load_scenario
from drake_objattn.world import shapes
from drake_objattn.world.families.base import BoxPrimitive, CylinderPrimitive
from drake_objattn.world.families.vessels import SUPPORT_STRIDE

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("key", sorted(shapes.MUG_PRESETS))
def test_the_off_table_geometries_are_the_wall_boxes_between_the_supports(key):
    mug = shapes.make_mug(key)
    off = mug.params["off_table"]
    assert isinstance(mug.collision[0], CylinderPrimitive)  # the base stays on the table
    walls = [i for i, p in enumerate(mug.collision)
             if isinstance(p, BoxPrimitive) and p.xyz[2] < mug.params["height"] / 2
             and abs(p.size[2]) > mug.params["height"] / 2]
    supports = sorted(set(walls) - set(off))
    assert set(off) <= set(walls)
    assert supports == walls[::SUPPORT_STRIDE]
    assert len(supports) >= 5  # a ring of feet: no tipping on two


@pytest.fixture(scope="module")
def settled_pour():
    """The pour world, arm at rest, after 0.3 s."""
    scenario = load_scenario(filename=ROOT / "diagrams" / "pour.yaml")
    builder = DiagramBuilder()
    parts = AddObjAttnWorld(builder, scenario, camera=False)
    builder.ExportInput(parts.actuation_input, "pr2.actuation")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    diagram.get_input_port().FixValue(simulator.get_mutable_context(), np.zeros(7))
    simulator.AdvanceTo(0.3)
    return parts, simulator.get_context()


def _contacts_with_table(parts, context):
    plant, inspector = parts.plant, parts.scene_graph.model_inspector()
    query = parts.scene_graph.get_query_output_port().Eval(
        parts.scene_graph.GetMyContextFromRoot(context))
    table = set(plant.GetCollisionGeometriesForBody(plant.GetBodyByName("table")))
    mug = parts.world.objects["mug"].body
    mine = set(plant.GetCollisionGeometriesForBody(mug))
    out = []
    for pair in query.ComputePointPairPenetration():
        ids = {pair.id_A, pair.id_B}
        if ids & table and ids & mine:
            out.append(inspector.GetName((ids & mine).pop()).split("::")[-1])
    return out


def test_the_mug_stands_on_the_cylinder_and_its_feet(settled_pour):
    parts, context = settled_pour
    touching = _contacts_with_table(parts, context)
    mug = shapes.make_mug("brown")
    boxes = sum(isinstance(p, BoxPrimitive) for p in mug.collision[1:25])
    assert len(touching) == 1 + boxes // SUPPORT_STRIDE
    assert "mug_collision0" in touching
    off = {f"mug_collision{i}" for i in mug.params["off_table"]}
    assert not off & set(touching)


def test_the_mug_stays_where_it_was_placed_and_upright(settled_pour):
    parts, context = settled_pour
    placed = parts.world.objects["mug"]
    X_WO = parts.plant.EvalBodyPoseInWorld(parts.plant.GetMyContextFromRoot(context),
                                           placed.body)
    np.testing.assert_allclose(X_WO.translation()[:2], placed.X_WO.translation()[:2], atol=5e-4)
    assert X_WO.rotation().matrix()[2, 2] > 1 - 1e-6


def test_the_filtered_walls_still_collide_with_everything_but_the_table(settled_pour):
    parts, _ = settled_pour
    plant, inspector = parts.plant, parts.scene_graph.model_inspector()
    mug = parts.world.objects["mug"]
    table = set(plant.GetCollisionGeometriesForBody(plant.GetBodyByName("table")))
    almond = set(plant.GetCollisionGeometriesForBody(parts.world.almonds[0]))
    for geometry in plant.GetCollisionGeometriesForBody(mug.body):
        index = int(inspector.GetName(geometry).rsplit("collision", 1)[1])
        assert inspector.CollisionFiltered(geometry, next(iter(table))) == (
            index in mug.off_table)
        assert not inspector.CollisionFiltered(geometry, next(iter(almond)))
