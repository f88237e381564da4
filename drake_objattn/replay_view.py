"""Where a Meshcat replay opens: framed on the table, the attended object
in view.

Every replay the commands write (`evaluate --replay_dir`, `simulate
--record`, `show-attention --record`) calls `frame_on` before it saves
`Meshcat.StaticHtml()`: the page then opens with the camera about 0.9 m from
the object (the target mug, or the box the attention picked), looking at it
from the robot's front right and above, so the mug, the bottle's mouth and
the table's near half fill the view (Meshcat's own default shows the whole
room and a mug a few pixels wide). `StaticHtml()` stores the pose as a
`set_target` command and the `/Cameras/default/rotated/<object>` position;
`camera_pose_in_html` reads them back (tests/test_replay_view.py).
"""

from __future__ import annotations

import base64
import re
import struct

import numpy as np

#: Camera distance from the framed point [m], its azimuth in the table plane
#: (from the world +x axis, i.e. from in front of the robot; negative = the
#: robot's right) and its elevation [deg].
DISTANCE = 0.9
AZIMUTH_DEG = -40.0
ELEVATION_DEG = 32.0
#: The framed point sits this far above the table top (mid-height of a mug).
ABOVE_TABLE = 0.06


def camera_for(target_in_world, *, distance: float = DISTANCE, azimuth_deg: float = AZIMUTH_DEG,
               elevation_deg: float = ELEVATION_DEG) -> np.ndarray:
    """The camera position that looks at `target_in_world` from `distance`
    at the given azimuth and elevation."""
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    direction = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    return np.asarray(target_in_world, float) + distance * direction


def frame_on(meshcat, target_in_world, **kwargs) -> tuple[np.ndarray, np.ndarray]:
    """Sets the Meshcat camera to look at `target_in_world` (see camera_for);
    returns (camera, target) in world coordinates."""
    target = np.asarray(target_in_world, float)
    camera = camera_for(target, **kwargs)
    meshcat.SetCameraPose(camera_in_world=camera, target_in_world=target)
    return camera, target


def object_point(world, name: str) -> np.ndarray:
    """The framed point of a table object: its footprint centre, ABOVE_TABLE
    over the table top (world: scene.World)."""
    obj = world.objects[name]
    cx, cy = obj.footprint_centre
    p = obj.X_WO.multiply(np.array([cx, cy, 0.0]))
    return np.array([p[0], p[1], world.table_top_z + ABOVE_TABLE])


def frame_on_object(meshcat, world, name: str | None = None):
    """frame_on the named object, else the first role-target object, else the
    middle of the objects on the table (or the table in front of the robot)."""
    if name is None:
        targets = [n for n, o in world.objects.items() if o.role == "target"]
        name = targets[0] if targets else None
    if name is not None:
        return frame_on(meshcat, object_point(world, name))
    points = [object_point(world, n) for n in world.objects]
    centre = (np.mean(points, axis=0) if points
              else np.array([0.7, -0.1, world.table_top_z + ABOVE_TABLE]))
    return frame_on(meshcat, centre)


def _commands(html: str):
    for blob in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html):
        yield base64.b64decode(blob)


def _doubles_after(data: bytes, key: bytes, count: int = 3) -> list[float] | None:
    """The first `count` msgpack float64 values after `key` in `data`."""
    at = data.find(key)
    if at < 0:
        return None
    out, i = [], at + len(key)
    while len(out) < count:
        i = data.find(b"\xcb", i)
        if i < 0:
            return None
        out.append(struct.unpack(">d", data[i + 1:i + 9])[0])
        i += 9
    return out


def camera_pose_in_html(html: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(camera, target) in world coordinates as a StaticHtml page opens, or
    None when the page sets no camera pose. Meshcat (three.js) is y-up: its
    (x, y, z) is the world's (x, z, -y)."""
    camera = target = None
    for data in _commands(html):
        if b"set_target" in data:
            target = _doubles_after(data, b"value")
        elif b"/Cameras/default/rotated/<object>" in data and b"position" in data:
            camera = _doubles_after(data, b"value")
    if camera is None or target is None:
        return None

    def world(v):
        return np.array([v[0], -v[2], v[1]])

    return world(camera), world(target)
