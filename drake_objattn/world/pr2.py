"""Our own PR2 model, built into a MultibodyPlant from the facts table.

Every link of models/pr2/pr2_facts.yaml becomes a rigid body (frame-only links
become FixedOffsetFrames) joined as the table says, except that

* only the seven right-arm joints (RIGHT_ARM_JOINTS) move: revolute joints
  with the table's limits, damping and a torque actuator with its effort
  limit; every other joint (torso lift, head pan/tilt, left arm, fingers) is
  welded at the posture in ``Pr2Config``;
* the sources' placeholder inertials (0.1 kg / 0.01 kg m^2 on the roll links,
  camera and Kinect links) are dropped: they are not measurements, and on the
  wrist roll they would dwarf the palm's real inertia;
* shapes are boxes of the table's mesh bounding boxes (no mesh files).

Counterbalance: the real arm hangs on a spring counterbalance (gravity alone
puts ~49 N m on the 30 N m shoulder lift). With ``counterbalance:
gravity_off`` the right arm is its own model instance with gravity disabled,
the way every PR2 simulator does it; see models/pr2/README.md for why this was
chosen over gravity compensation in the torque path.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.geometry import Box as BoxShape
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    Frame,
    ModelInstanceIndex,
    RevoluteJoint,
    RotationalInertia,
    SpatialInertia,
    WeldJoint,
)

from drake_objattn.scenario import Pr2Config
from drake_objattn.world.pr2_facts import (
    DEFAULT_FACTS_FILE,
    RIGHT_ARM_JOINTS,
    Pr2Facts,
    load_pr2_facts,
)

LEFT_ARM_JOINTS = tuple("l" + name[1:] for name in RIGHT_ARM_JOINTS)
ROOT_LINK = "base_footprint"
TOOL_FRAME = "r_gripper_tool_frame"
#: Joints of the table that are left out: the simulated gripper-gap DOF (its
#: child is a placeholder frame) has no place in a welded gripper.
SKIPPED_JOINTS = ("r_gripper_joint", "l_gripper_joint")
#: Links whose collision boxes are registered (the moving arm, the body it
#: could hit). The rest of the robot only has visuals.
COLLISION_LINK_PREFIXES = ("r_upper_arm_link", "r_forearm_link", "r_wrist_flex_link",
                           "r_gripper_palm_link", "r_gripper_l_finger", "r_gripper_r_finger",
                           "base_link", "torso_lift_link")

#: Shapes thinner than this (the sources' 1 mm marker cubes) are not drawn.
MIN_SHAPE_SIZE = 0.005

_LIGHT = (0.85, 0.85, 0.87, 1.0)
_DARK = (0.18, 0.18, 0.20, 1.0)
_ACCENT = (0.25, 0.35, 0.55, 1.0)


@dataclasses.dataclass(frozen=True)
class Pr2Model:
    """Handles to the PR2 inside a plant."""

    body_instance: ModelInstanceIndex  # base, torso, head, left arm (welded)
    arm_instance: ModelInstanceIndex  # the seven-joint right arm and gripper
    arm_joint_names: tuple[str, ...]
    effort_limits: np.ndarray  # (7,) N m, chain order
    position_lower: np.ndarray  # (7,) rad (-inf for continuous joints)
    position_upper: np.ndarray
    q0: np.ndarray  # (7,) initial right-arm angles
    frames: dict  # link name -> Frame, for every link of the table
    collision_bodies: tuple  # bodies carrying collision boxes (self-contact is filtered)

    def frame(self, name: str) -> Frame:
        if name not in self.frames:  # a ValueError: a scenario's camera.frame names it
            optical = sorted(f for f in self.frames if f.endswith("optical_frame"))
            raise UnknownFrameError(f"the PR2 model has no frame {name!r} (camera.frame: one of "
                                    f"{', '.join(optical)})")
        return self.frames[name]


class UnknownFrameError(KeyError, ValueError):
    """A frame name the PR2 model does not have."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


def joint_motion(joint, q: float) -> RigidTransform:
    """X_JC: the child's pose in the joint frame at position q."""
    if joint.type == "fixed" or q == 0.0:
        return RigidTransform()
    axis = np.asarray(joint.axis, dtype=float)
    if joint.type in ("revolute", "continuous"):
        return RigidTransform(RotationMatrix(AngleAxis(q, axis / np.linalg.norm(axis))), [0, 0, 0])
    if joint.type == "prismatic":
        return RigidTransform(q * axis)
    raise ValueError(f"joint {joint.name!r} has unknown type {joint.type!r}")


def joint_origin(joint) -> RigidTransform:
    """X_PJ: the joint frame in the parent link frame (the table's origin)."""
    return RigidTransform(RollPitchYaw(joint.origin_rpy), np.asarray(joint.origin_xyz))


def welded_posture(config: Pr2Config) -> dict[str, float]:
    """Angles of every welded (non-fixed) joint, from the configuration."""
    posture = {
        "torso_lift_joint": config.torso_lift,
        "head_pan_joint": config.head_pan,
        "head_tilt_joint": config.head_tilt,
    }
    posture.update(zip(LEFT_ARM_JOINTS, config.left_arm_q))
    for side in "rl":
        for finger in ("l_finger_joint", "r_finger_joint", "l_finger_tip_joint",
                       "r_finger_tip_joint"):
            posture[f"{side}_gripper_{finger}"] = config.finger_angle
    return posture


def _spatial_inertia(link) -> SpatialInertia:
    if link is None or link.mass is None or link.is_placeholder or _looks_placeholder(link):
        return SpatialInertia.Zero()
    ixx, iyy, izz, ixy, ixz, iyz = link.inertia
    return SpatialInertia.MakeFromCentralInertia(
        link.mass, np.asarray(link.com), RotationalInertia(ixx, iyy, izz, ixy, ixz, iyz)
    )


def _needs_body(link) -> bool:
    """A welded link needs a body only for real mass or a visible shape."""
    if link is None or link.mass is None:
        return False
    has_shape = any(min(box.size) >= MIN_SHAPE_SIZE for box in link.boxes)
    return has_shape or not _spatial_inertia(link).get_mass() == 0.0


def _looks_placeholder(link) -> bool:
    """The sources' stand-in inertials: <= 0.1 kg with a round-number diagonal
    inertia (0.01 or 0.001 kg m^2) and no products."""
    ixx, iyy, izz, ixy, ixz, iyz = link.inertia
    return (link.mass <= 0.1 and ixy == ixz == iyz == 0.0 and ixx == iyy
            and ixx in (0.01, 0.001, 0.0001))


def _link_colour(name: str) -> tuple:
    if "gripper" in name or "wrist" in name or "forearm_roll" in name:
        return _DARK
    if "shoulder_pan" in name or "head_tilt" in name:
        return _ACCENT
    return _LIGHT


def add_pr2(
    plant: MultibodyPlant,
    config: Pr2Config,
    *,
    facts: Pr2Facts | None = None,
) -> Pr2Model:
    """Adds the PR2 to `plant` (before Finalize) and returns its handles.

    The base is welded to the world at config.base_xy_yaw. The right arm's
    bodies get their own model instance "pr2_right_arm"; with
    config.counterbalance == "gravity_off" gravity is disabled on it.
    """
    facts = facts or load_pr2_facts(config.facts_file or DEFAULT_FACTS_FILE)
    body_instance = plant.AddModelInstance("pr2")
    arm_instance = plant.AddModelInstance("pr2_right_arm")
    arm_links = set(facts.subtree_links(RIGHT_ARM_JOINTS[0]))
    posture = welded_posture(config)

    frames: dict[str, Frame] = {}
    root = plant.AddRigidBody(ROOT_LINK, body_instance, SpatialInertia.Zero())
    frames[ROOT_LINK] = root.body_frame()
    x, y, yaw_deg = config.base_xy_yaw
    plant.WeldFrames(
        plant.world_frame(), root.body_frame(),
        RigidTransform(RollPitchYaw(0, 0, np.deg2rad(yaw_deg)), [x, y, 0.0]),
    )
    collision_bodies = []

    def visit(link_name: str):
        for joint in facts.child_joints(link_name):
            if joint.name in SKIPPED_JOINTS:
                continue
            child = facts.links.get(joint.child)
            parent_frame = frames[link_name]
            instance = arm_instance if joint.child in arm_links else body_instance
            if joint.name not in RIGHT_ARM_JOINTS and not _needs_body(child):
                # A frame-only link (or one with neither real mass nor shape):
                # a fixed offset from its parent, which costs the solver nothing.
                X_PC = joint_origin(joint) @ joint_motion(joint, posture.get(joint.name, 0.0))
                frames[joint.child] = plant.AddFrame(
                    FixedOffsetFrame(joint.child, parent_frame, X_PC, instance)
                )
            else:
                body = plant.AddRigidBody(joint.child, instance, _spatial_inertia(child))
                frames[joint.child] = body.body_frame()
                _add_link_geometry(plant, body, child, collision_bodies)
                _add_joint(plant, joint, parent_frame, body.body_frame(), posture, instance)
            visit(joint.child)

    visit(ROOT_LINK)

    if config.counterbalance == "gravity_off":
        plant.set_gravity_enabled(arm_instance, False)

    arm = [facts.joints[n] for n in RIGHT_ARM_JOINTS]
    return Pr2Model(
        body_instance=body_instance,
        arm_instance=arm_instance,
        arm_joint_names=RIGHT_ARM_JOINTS,
        effort_limits=np.array([j.effort_limit for j in arm], dtype=float),
        position_lower=np.array([-np.inf if j.lower is None else j.lower for j in arm]),
        position_upper=np.array([np.inf if j.upper is None else j.upper for j in arm]),
        q0=np.asarray(config.right_arm_q0, dtype=float),
        frames=frames,
        collision_bodies=tuple(dict.fromkeys(collision_bodies)),
    )


def _add_joint(plant, joint, parent_frame, child_frame, posture, instance):
    if joint.name in RIGHT_ARM_JOINTS:
        frame_on_parent = plant.AddFrame(
            FixedOffsetFrame(f"{joint.name}_parent", parent_frame, joint_origin(joint), instance)
        )
        revolute = plant.AddJoint(
            RevoluteJoint(joint.name, frame_on_parent, child_frame, np.asarray(joint.axis),
                          joint.damping)
        )
        if joint.lower is not None:
            revolute.set_position_limits([joint.lower], [joint.upper])
        if joint.velocity_limit is not None:
            revolute.set_velocity_limits([-joint.velocity_limit], [joint.velocity_limit])
        plant.AddJointActuator(joint.name.replace("_joint", "_motor"), revolute,
                               joint.effort_limit)
    else:
        X_PC = joint_origin(joint) @ joint_motion(joint, posture.get(joint.name, 0.0))
        plant.AddJoint(WeldJoint(joint.name, parent_frame, child_frame, X_PC))


def _add_link_geometry(plant, body, link, collision_bodies):
    if link is None or not plant.geometry_source_is_registered():
        return
    wants_collision = link.name.startswith(COLLISION_LINK_PREFIXES)
    friction = CoulombFriction(0.8, 0.6)
    for i, box in enumerate(link.boxes):
        if min(box.size) < MIN_SHAPE_SIZE:  # the sources' 1 mm marker cubes
            continue
        X_BG = RigidTransform(np.asarray(box.center))
        if box.role == "visual":
            plant.RegisterVisualGeometry(body, X_BG, BoxShape(*box.size), f"{link.name}_visual{i}",
                                         np.asarray(_link_colour(link.name)))
        elif wants_collision:
            plant.RegisterCollisionGeometry(body, X_BG, BoxShape(*box.size),
                                            f"{link.name}_collision{i}", friction)
            collision_bodies.append(body)


def filter_collisions_within(plant, scene_graph, bodies) -> None:
    """Excludes contact among the given bodies' collision geometries."""
    geometry_set = GeometrySet()
    for body in bodies:
        for geometry_id in plant.GetCollisionGeometriesForBody(body):
            geometry_set.Add(geometry_id)
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(geometry_set)
    )
