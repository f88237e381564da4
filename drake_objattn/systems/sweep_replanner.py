"""SweepReplanner: the sweep teacher that re-aims the push from the true state at every control step."""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from drake_objattn.timing import CONTROL_DT


def free_body_slice(plant, name: str) -> tuple[int, int]:
    """(first position index, first velocity index) of the floating body
    `name` in the plant's state vector [q; v] (quaternion wxyz then xyz;
    angular then translational velocity, both in the world)."""
    if not plant.HasBodyNamed(name):
        raise ValueError(f"the plant has no body named {name!r}")
    body = plant.GetBodyByName(name)
    if not body.is_floating_base_body():
        raise ValueError(f"body {name!r} is not a free body")
    return (int(body.floating_positions_start()),
            plant.num_positions() + int(body.floating_velocities_start_in_v()))


class SweepReplanner(LeafSystem):
    """(arm_state, plant_state) -> torque, sample-and-hold at `period`.

    .. pydrake_system::

        name: SweepReplanner
        input_ports:
        - arm_state
        - plant_state
        output_ports:
        - torque
        - brush_command

    A periodic discrete update at t = 0, period, 2 period, ... reads
    ``arm_state`` (q, v of the 7 arm joints) and ``plant_state`` (the world
    plant's full state, the training-time ground truth: the orange's pose
    and velocity, the dustpan's pose), runs `law`
    (tasks/sweep/replan.SweepPushLaw: the cleared plan before the push,
    the push re-aimed from the orange's present centre after) and holds its
    result: ``torque`` (7,) [N m], within the effort limits, for the
    TorqueOutput; ``brush_command`` (6,): the brush front edge's target
    (3,) [m] and commanded velocity (3,) [m/s] in the world. Both are state
    output ports (no direct feedthrough), zero before the first update.

    `plant`: the world plant whose state ``plant_state`` carries (only its
    state size and the two bodies' indices are kept); `orange`, `dustpan`:
    their body names; `orange_centre_height` [m]: the orange's centre above
    its body origin (tasks/sweep/success.fruit_centre_offset).
    """

    def __init__(self, *, law, plant, orange: str, dustpan: str, orange_centre_height: float,
                 period: float = CONTROL_DT):
        super().__init__()
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period={period!r} must be finite and > 0")
        if not (np.isfinite(orange_centre_height) and 0 <= orange_centre_height < 0.2):
            raise ValueError(f"orange_centre_height={orange_centre_height!r} must be in [0, 0.2) m")
        if not callable(law):
            raise ValueError(f"law={law!r} must be callable (a SweepPushLaw)")
        self._law, self._period = law, float(period)
        self._orange = free_body_slice(plant, orange)
        self._dustpan = free_body_slice(plant, dustpan)
        self._lift = np.array([0.0, 0.0, float(orange_centre_height)])
        self._arm_port = self.DeclareVectorInputPort("arm_state", 14)
        self._plant_port = self.DeclareVectorInputPort("plant_state",
                                                       plant.num_multibody_states())
        self._torque_state = self.DeclareDiscreteState(7)
        self._brush_state = self.DeclareDiscreteState(6)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self._torque_port = self.DeclareStateOutputPort("torque", self._torque_state)
        self._brush_port = self.DeclareStateOutputPort("brush_command", self._brush_state)

    @staticmethod
    def AddToBuilder(*, builder, parts, law, fruit: str, dustpan: str,
                     orange_centre_height: float, name: str = "sweep_replanner"):
        """Adds a SweepReplanner running `law` (tasks/sweep/replan_rig builds
        one for a layout) for the world `parts` (diagram.AddObjAttnWorld) and
        connects its inputs to the plant's arm and full state outputs."""
        plant = parts.plant
        system = builder.AddNamedSystem(name, SweepReplanner(
            law=law, plant=plant, orange=parts.world.objects[fruit].body.name(),
            dustpan=parts.world.objects[dustpan].body.name(),
            orange_centre_height=orange_centre_height))
        builder.Connect(plant.get_state_output_port(parts.world.pr2.arm_instance),
                        system.get_arm_state_input_port())
        builder.Connect(plant.get_state_output_port(), system.get_plant_state_input_port())
        return system

    @property
    def law(self):
        return self._law

    @property
    def period(self) -> float:
        return self._period

    def get_arm_state_input_port(self):
        return self._arm_port

    def get_plant_state_input_port(self):
        return self._plant_port

    def get_torque_output_port(self):
        return self._torque_port

    def get_brush_command_output_port(self):
        return self._brush_port

    def objects_from_state(self, x) -> tuple[np.ndarray, np.ndarray, RigidTransform]:
        """(orange centre (3,), its velocity (3,), X_WD) from a plant state."""
        x = np.asarray(x, float)
        i, j = self._orange
        R = RotationMatrix(Quaternion(x[i:i + 4] / np.linalg.norm(x[i:i + 4])))
        r = R.multiply(self._lift)
        centre = x[i + 4:i + 7] + r
        velocity = x[j + 3:j + 6] + np.cross(x[j:j + 3], r)
        k, _ = self._dustpan
        X_WD = RigidTransform(Quaternion(x[k:k + 4] / np.linalg.norm(x[k:k + 4])), x[k + 4:k + 7])
        return centre, velocity, X_WD

    def _update(self, context, discrete_state):
        arm = np.asarray(self._arm_port.Eval(context), float)
        centre, velocity, X_WD = self.objects_from_state(self._plant_port.Eval(context))
        command = self._law(context.get_time(), arm[:7], arm[7:], centre, velocity, X_WD)
        discrete_state.get_mutable_vector(self._torque_state).SetFromVector(command.torque)
        discrete_state.get_mutable_vector(self._brush_state).SetFromVector(
            np.concatenate([command.brush_target, command.brush_velocity]))
