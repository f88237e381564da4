"""The PR2 facts table (models/pr2/pr2_facts.yaml) as typed Python records.

Pure Python + numpy (no pydrake): the table is read once, each joint and link
becomes a small frozen record, and the kinematic tree can be walked by name.
Conventions are the table's own (ROS axes, fixed-axis roll-pitch-yaw, inertia
about the COM in link-parallel axes); see models/pr2/README.md.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np
import yaml

from drake_objattn import resources

MODELS_DIR = resources.pr2_models_dir()
DEFAULT_FACTS_FILE = resources.pr2_facts_path()

#: The seven torque-controlled right-arm joints, in chain order.
RIGHT_ARM_JOINTS = (
    "r_shoulder_pan_joint",
    "r_shoulder_lift_joint",
    "r_upper_arm_roll_joint",
    "r_elbow_flex_joint",
    "r_forearm_roll_joint",
    "r_wrist_flex_joint",
    "r_wrist_roll_joint",
)


@dataclasses.dataclass(frozen=True)
class JointFact:
    """One joint row: the child's pose in the parent at q = 0, and limits."""

    name: str
    type: str  # fixed | revolute | continuous | prismatic
    parent: str
    child: str
    origin_xyz: tuple[float, float, float]
    origin_rpy: tuple[float, float, float]
    axis: tuple[float, float, float] | None = None
    lower: float | None = None
    upper: float | None = None
    effort_limit: float | None = None
    velocity_limit: float | None = None
    damping: float = 0.0


@dataclasses.dataclass(frozen=True)
class Box:
    """An axis-aligned box in the link frame (from a mesh bounding box)."""

    role: str  # visual | collision
    size: tuple[float, float, float]
    center: tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class LinkFact:
    """One link row. mass None marks a frame-only link."""

    name: str
    mass: float | None
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # (ixx, iyy, izz, ixy, ixz, iyz) about the COM, link-parallel axes.
    inertia: tuple[float, float, float, float, float, float] = (0.0,) * 6
    boxes: tuple[Box, ...] = ()
    is_placeholder: bool = False


@dataclasses.dataclass(frozen=True)
class Pr2Facts:
    """The whole table: joints and links by name, cameras, derived figures."""

    path: Path
    joints: dict[str, JointFact]
    links: dict[str, LinkFact]
    cameras: dict[str, dict]
    derived: dict

    def child_joints(self, link: str) -> list[JointFact]:
        """Joints whose parent is `link`, in table order."""
        return [j for j in self.joints.values() if j.parent == link]

    def subtree_links(self, joint_name: str) -> list[str]:
        """All links at and below the child of `joint_name`."""
        out, stack = [], [self.joints[joint_name].child]
        while stack:
            link = stack.pop()
            out.append(link)
            stack.extend(j.child for j in self.child_joints(link))
        return out

    def chain(self, root: str, tip: str) -> list[JointFact]:
        """The joints from link `root` down to link `tip`, root first."""
        by_child = {j.child: j for j in self.joints.values()}
        out, link = [], tip
        while link != root:
            if link not in by_child:
                raise KeyError(f"link {tip!r} is not below {root!r} in {self.path}")
            out.append(by_child[link])
            link = by_child[link].parent
        return out[::-1]


def _vec3(row: dict, key: str, where: str) -> tuple[float, float, float]:
    value = row.get(key, [0.0, 0.0, 0.0])
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,):
        raise ValueError(f"{where}: {key}={value!r} must be 3 numbers")
    return tuple(float(v) for v in arr)


def _inertia_row(name: str, row: dict) -> tuple[float, ...]:
    """(ixx, iyy, izz, ixy, ixz, iyz), preferring the drake_models value where
    the main value is not physically valid (the table names two such links)."""
    main = row["inertia"]
    inertia = (main["ixx"], main["iyy"], main["izz"], main["ixy"], main["ixz"], main["iyz"])
    override = (row.get("drake_models") or {}) if isinstance(row.get("drake_models"), dict) else {}
    if not _principal_moments_valid(inertia) and "inertia_ixx_ixy_ixz_iyy_iyz_izz" in override:
        ixx, ixy, ixz, iyy, iyz, izz = override["inertia_ixx_ixy_ixz_iyy_iyz_izz"]
        inertia = (ixx, iyy, izz, ixy, ixz, iyz)
    if not _principal_moments_valid(inertia):
        raise ValueError(f"link {name!r}: inertia {inertia!r} is not physically valid")
    return tuple(float(v) for v in inertia)


def _principal_moments_valid(inertia) -> bool:
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    matrix = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    m = np.linalg.eigvalsh(matrix)
    tol = 1e-12 * max(1.0, m.max())
    return bool(m.min() >= -tol and m[0] + m[1] >= m[2] - tol)


def _parse_joint(name: str, row: dict) -> JointFact:
    where = f"joint {name!r}"
    limits = row.get("position_limits")
    lower = upper = None
    if isinstance(limits, dict):
        lower, upper = float(limits["lower"]), float(limits["upper"])
    return JointFact(
        name=name,
        type=row["type"],
        parent=row["parent"],
        child=row["child"],
        origin_xyz=_vec3(row, "origin_xyz", where),
        origin_rpy=_vec3(row, "origin_rpy", where),
        axis=_vec3(row, "axis", where) if "axis" in row else None,
        lower=lower,
        upper=upper,
        effort_limit=row.get("effort_limit"),
        velocity_limit=row.get("velocity_limit"),
        damping=float(row.get("damping", 0.0)),
    )


def _parse_link(name: str, row: dict) -> LinkFact:
    boxes = []
    for geom in row.get("geometry") or []:
        if "bbox_min" in geom:
            lo, hi = np.asarray(geom["bbox_min"]), np.asarray(geom["bbox_max"])
            boxes.append(Box(geom["role"], tuple(hi - lo), tuple((hi + lo) / 2)))
        elif "box_size" in geom:
            boxes.append(
                Box(geom["role"], tuple(geom["box_size"]), tuple(geom.get("origin_xyz", (0, 0, 0))))
            )
    mass = row.get("mass")
    if mass is None or mass == "none":
        return LinkFact(name=name, mass=None, boxes=tuple(boxes))
    return LinkFact(
        name=name,
        mass=float(mass),
        com=_vec3(row, "com_xyz", f"link {name!r}"),
        inertia=_inertia_row(name, row),
        boxes=tuple(boxes),
        is_placeholder="placeholder" in str(row.get("note", "")),
    )


#: The YAML loader of the facts table: libyaml's scanner and parser under
#: PyYAML's safe constructors where PyYAML was built with libyaml (the same
#: table, in 0.04 s instead of 0.23 s of every process that builds a PR2),
#: else the pure-Python one.
FACTS_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_pr2_facts(path: str | Path = DEFAULT_FACTS_FILE) -> Pr2Facts:
    """Reads the facts table (once per file and process); a missing file or
    a malformed row names itself."""
    return _load_pr2_facts(str(Path(path).resolve()))


@functools.lru_cache(maxsize=4)
def _load_pr2_facts(path: str) -> Pr2Facts:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"PR2 facts file not found: {path}")
    with open(path) as f:
        table = yaml.load(f, Loader=FACTS_LOADER)
    if not isinstance(table, dict) or table.get("schema") != "pr2_facts/1":
        raise ValueError(f"{path}: expected 'schema: pr2_facts/1' at the top")
    joints, links = {}, {}
    for name, row in table["joints"].items():
        try:
            joints[name] = _parse_joint(name, row)
        except (KeyError, TypeError) as e:
            raise ValueError(f"{path}: joint {name!r} is malformed ({e!r})") from e
    for name, row in table["links"].items():
        try:
            links[name] = _parse_link(name, row)
        except (KeyError, TypeError) as e:
            raise ValueError(f"{path}: link {name!r} is malformed ({e!r})") from e
    return Pr2Facts(
        path=path,
        joints=joints,
        links=links,
        cameras=dict(table.get("cameras", {})),
        derived=dict(table.get("derived", {})),
    )
