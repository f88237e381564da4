"""The counterbalance model of the right arm: a controller plant whose gravity
torques the counterbalance cancels.

The real PR2 arm hangs on an adjustable spring counterbalance set for the arm
and its payload. We model it in two parts:

* the arm and the rigidly held object (bottle or brush) feel no gravity in the
  simulation (``Pr2Config.counterbalance: gravity_off``, as every PR2
  simulator does) -- exact, free, and invisible to linearisations;
* the loose payload (the almonds resting in the bottle) is carried by a
  torque tau_cb(q) = -tau_g(q) of a point mass at the almonds' starting centre
  of mass, computed on this controller plant (arm + held object + payload)
  and added to the commanded torque outside the effort limits, the way the
  spring adds to the motors.

With ``counterbalance: none`` the simulated arm feels gravity and nothing
compensates it (for tests and experiments).
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, SpatialInertia, UnitInertia

from drake_objattn.scenario import Scenario
from drake_objattn.world import shapes
from drake_objattn.world.objects import spatial_inertia_of
from drake_objattn.world.pr2 import TOOL_FRAME, Pr2Model, add_pr2
from drake_objattn.world.scene import X_TOOL_BOTTLE, X_TOOL_SWEEPER, almond_offsets


def payload_in_bottle(scenario: Scenario) -> tuple[float, np.ndarray]:
    """(mass [kg], centre of mass in the bottle frame) of the almonds at rest."""
    held = scenario.held
    if held.kind != "bottle" or held.num_almonds == 0:
        return 0.0, np.zeros(3)
    offsets = almond_offsets(shapes.make_bottle(name="bottle"), count=held.num_almonds,
                             radius=held.almond_radius)
    centres = offsets + [0.0, 0.0, held.almond_radius]  # sphere centres above the origins
    return held.num_almonds * held.almond_mass, centres.mean(axis=0)


def make_counterbalance_plant(scenario: Scenario, *, payload: bool = True
                              ) -> tuple[MultibodyPlant, Pr2Model]:
    """A geometry-free plant of the PR2 with the held object and (with
    `payload`) the almonds' point mass, whose gravity torques are what the
    counterbalance cancels. Bodies whose gravity is already off in the
    simulation stay off here. Without the payload it is the arm model a
    controller uses (the counterbalance already carries the almonds).
    A held bottle gets a "bottle_mouth" frame."""
    plant = MultibodyPlant(time_step=0.0)
    pr2 = add_pr2(plant, scenario.pr2)
    tool = pr2.frame(TOOL_FRAME)
    if scenario.held.kind in ("bottle", "sweeper"):
        obj = (shapes.make_bottle(name="bottle") if scenario.held.kind == "bottle"
               else shapes.make_sweeper(name="sweeper"))
        X_TO = X_TOOL_BOTTLE if scenario.held.kind == "bottle" else X_TOOL_SWEEPER
        held = plant.AddRigidBody(obj.name, pr2.arm_instance, spatial_inertia_of(obj))
        plant.WeldFrames(tool, held.body_frame(), X_TO)
        if scenario.held.kind == "bottle":
            plant.AddFrame(FixedOffsetFrame("bottle_mouth", held.body_frame(),
                                            RigidTransform(np.asarray(obj.mouth_xyz))))
        mass, p_BP = payload_in_bottle(scenario)
        if mass > 0 and payload:
            payload_instance = plant.AddModelInstance("payload")
            payload = plant.AddRigidBody(
                "payload", payload_instance,
                SpatialInertia(mass, np.zeros(3), UnitInertia(1e-6, 1e-6, 1e-6)))
            plant.WeldFrames(held.body_frame(), payload.body_frame(), RigidTransform(p_BP))
    plant.Finalize()
    return plant, pr2
