"""ClutteredMugRenderer: head camera frames of the target mug among clutter
whose layout is redrawn every K frames (the cluttered pretraining of the
raw-pixel baseline, `objattn pretrain-rawpixels --redraw_clutter_every K`).

Frame i belongs to layout block b = i // K. Block b's world is the
scenario's with its random_seed replaced by `block_seed(scenario seed, b)`
(numpy SeedSequence of (scenario seed, CLUTTER_STREAM, b)), so the other
objects (the scenario's clutter placements and its procedural clutter, and
the table texture) come from the seed and the block index alone. The odd
blocks are bare: the same seed's world without any object but the mug, so
that half the frames show the bare table the plain evaluation uses and half
the clutter of the scenario's family.

Inside a block one world is built, with the mug fixed at the block's first
spot (the clutter is placed around it, as in any scene of the scenario);
for the block's other frames the mug's free body is moved, and every other
object whose footprint circle would overlap the mug's is moved out of the
camera's view for that frame (no frame shows interpenetrating objects, and
the mug's positions, the labels, are those of the bare renderer).
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

#: Second entry of the layout blocks' seeds (evaluate's layouts use 23).
CLUTTER_STREAM = 31
#: Where an object that would overlap the mug waits for the frame [m]: far
#: below the table, out of the head camera's view.
HIDDEN_XYZ = (0.0, 0.0, -50.0)
#: Gap kept between the mug's footprint and any other object's [m] (as in
#: world/scene.py's placement).
GAP = 0.01


def check_redraw_every(k) -> int:
    """K as an int >= 1 (ValueError naming the bad value)."""
    if isinstance(k, bool) or int(k) != k or k < 1:
        raise ValueError(f"--redraw_clutter_every {k!r} must be a whole number of frames >= 1")
    return int(k)


def block_seed(scenario_seed: int, block: int) -> int:
    """The random_seed of layout block `block`'s world."""
    state = np.random.SeedSequence([int(scenario_seed), CLUTTER_STREAM, int(block)])
    return int(state.generate_state(1)[0] % (2**31 - 1))


def is_bare_block(block: int) -> bool:
    """The odd blocks show the bare table (half the frames)."""
    return int(block) % 2 == 1


def block_scenario(scenario, block: int, xy_yaw_deg):
    """Block `block`'s scenario: the mug fixed at `xy_yaw_deg`, no almonds,
    the block's seed, and for a bare block no object but the mug."""
    from drake_objattn.tasks.pour.conditions import condition_scenario

    out = condition_scenario(scenario, tuple(xy_yaw_deg), num_almonds=0)
    out.random_seed = block_seed(scenario.random_seed, block)
    return bare(out) if is_bare_block(block) else out


def bare(scenario):
    """The scenario (changed in place) with no object but the pour target and no clutter."""
    from drake_objattn.tasks.pour.conditions import target_container

    target = target_container(scenario).name
    scenario.objects = [p for p in scenario.objects if p.name == target]
    scenario.clutter = dataclasses.replace(scenario.clutter, count_min=0, count_max=0)
    return scenario


class ClutteredMugRenderer:
    """Renders frame i with the mug at spots[i], in layout block i // every."""

    def __init__(self, scenario, spots, every: int):
        from drake_objattn.tasks.pour.conditions import target_container

        self.scenario, self.every = scenario, check_redraw_every(every)
        self.spots = np.asarray(spots, float).reshape(-1, 3)
        self.target = target_container(scenario).name
        self._block = None

    def _build(self, block: int):
        from drake_objattn.diagram import MakeObjAttnDiagram

        scenario = block_scenario(self.scenario, block, self.spots[block * self.every])
        self.station = MakeObjAttnDiagram(scenario)
        self.context = self.station.diagram.CreateDefaultContext()
        self.plant_context = self.station.plant.GetMyMutableContextFromRoot(self.context)
        placed = self.station.world.objects
        self.mug = placed[self.target]
        # A welded object (placement.welded) stays where it is: it cannot be moved.
        self.others = [o for name, o in placed.items()
                       if name != self.target and o.body.is_floating_base_body()]
        self._block = block

    def block_of(self, i: int) -> int:
        return int(i) // self.every

    def render(self, i: int) -> np.ndarray:
        """(H, W, 3) uint8 head camera frame i."""
        from pydrake.math import RigidTransform, RollPitchYaw

        from drake_objattn.simulate import render_now

        block = self.block_of(i)
        if block != self._block:
            self._build(block)
        x, y, yaw_deg = self.spots[i]
        yaw = np.deg2rad(yaw_deg)
        plant = self.station.plant
        z = float(self.mug.X_WO.translation()[2])
        plant.SetFreeBodyPose(self.plant_context, self.mug.body,
                              RigidTransform(RollPitchYaw(0.0, 0.0, yaw), [x, y, z]))
        mx, my = self.mug.footprint_in_world(x, y, yaw)
        for other in self.others:
            ox, oy = other.footprint_in_world(*other.X_WO.translation()[:2],
                                              RollPitchYaw(other.X_WO.rotation()).yaw_angle())
            clear = np.hypot(ox - mx, oy - my) >= other.radius + self.mug.radius + GAP
            plant.SetFreeBodyPose(self.plant_context, other.body,
                                  other.X_WO if clear else RigidTransform(list(HIDDEN_XYZ)))
        rgb, _ = render_now(self.station, self.context)
        return rgb


#: Second entry of the GPS conditions' layout seeds (train-policy --redraw_layout).
CONDITION_STREAM = 37


def condition_layout(cond_scenario, scenario_seed: int, index: int):
    """GPS condition `index`'s scenario with its own layout (train-policy
    --redraw_layout): its random_seed from (scenario seed, CONDITION_STREAM,
    index); the odd conditions bare (no object but the target, no clutter),
    as the odd blocks of the pretraining frames."""
    out = copy.deepcopy(cond_scenario)
    state = np.random.SeedSequence([int(scenario_seed), CONDITION_STREAM, int(index)])
    out.random_seed = int(state.generate_state(1)[0] % (2**31 - 1))
    return bare(out) if is_bare_block(index) else out
