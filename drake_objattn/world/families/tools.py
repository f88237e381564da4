"""The sweeping tools: a dustpan (open edge on +x) and a hand brush."""

from __future__ import annotations

import numpy as np
import trimesh

from drake_objattn.world import mesh as M
from drake_objattn.world import primitives
from drake_objattn.world.families.base import (
    RGBA,
    BoxPrimitive,
    CylinderPrimitive,
    Primitive,
    ProceduralObject,
    build,
    remap_uvs,
)
from drake_objattn.world.textures import to_uint8, value_noise


def make_dustpan(
    name: str = "dustpan",
    *,
    width: float = 0.22,
    depth: float = 0.18,
    back_height: float = 0.07,
    front_height: float = 0.015,
    wall: float = 0.004,
    rgba: RGBA = (0.2, 0.35, 0.8, 1.0),
    mass: float = 0.15,
) -> ProceduralObject:
    """A dustpan: floor, back wall, sloped side walls and a handle.

    The open front edge is the +x side at table level (floor thickness
    ``wall``); the handle leaves the back wall towards -x, rising slightly.
    """
    if not 0 < wall < 0.2 * min(width, depth):
        raise ValueError(f"wall={wall!r} must be positive and small compared to width/depth")
    if not 0 < front_height <= back_height:
        raise ValueError(f"need 0 < front_height={front_height!r} <= back_height={back_height!r}")
    x0, x1 = -depth / 2, depth / 2
    parts: list[trimesh.Trimesh] = []
    collision: list[Primitive] = []
    floor_size = (depth, width, wall)
    floor_c = (0.0, 0.0, wall / 2)
    parts.append(primitives.box(floor_size, center=floor_c))
    collision.append(BoxPrimitive(floor_size, floor_c))
    back_size = (wall, width, back_height)
    back_c = (x0 + wall / 2, 0.0, back_height / 2)
    parts.append(primitives.box(back_size, center=back_c))
    collision.append(BoxPrimitive(back_size, back_c))
    side_poly = [(x0, 0.0), (x1, 0.0), (x1, front_height), (x0, back_height)]
    steps = 5
    for sign in (-1.0, 1.0):
        y_outer = sign * width / 2
        prism = primitives.extrude_polygon(side_poly, wall)  # polygon (x, z) in xy, extruded along +z
        # Rx(pi/2): (x, y, z) -> (x, -z, y): polygon y -> height, extrusion -> -y.
        y_off = y_outer + wall if sign < 0 else y_outer
        parts.append(M.transform(prism, rpy=(np.pi / 2, 0.0, 0.0), xyz=(0.0, y_off, 0.0)))
        for k in range(steps):
            xa = x0 + depth * k / steps
            xb = x0 + depth * (k + 1) / steps
            xm = 0.5 * (xa + xb)
            hz = back_height + (front_height - back_height) * (xm - x0) / depth
            collision.append(BoxPrimitive((xb - xa, wall, hz), (xm, y_outer - sign * wall / 2, hz / 2)))
    # Handle: from the top of the back wall, rising 15 degrees towards -x.
    h_len, h_rad = 0.12, 0.011
    pitch = -(np.pi / 2 - np.deg2rad(15.0))  # cylinder z axis -> pointing -x and up
    d = np.array([np.sin(pitch), 0.0, np.cos(pitch)])
    start = np.array([x0 + wall, 0.0, back_height - h_rad])
    centre = start + d * h_len / 2
    handle = M.transform(primitives.cylinder(h_rad, h_len, segments=20), rpy=(0.0, pitch, 0.0), xyz=centre)
    parts.append(handle)
    collision.append(CylinderPrimitive(h_rad, h_len, tuple(centre), (0.0, pitch, 0.0)))
    visual = M.merge(parts)
    return build(
        name, "dustpan", visual, rgba, None, collision, mass,
        frames={"front_edge": (x1, 0.0, 0.0)},
        params={"width": width, "depth": depth, "back_height": back_height, "front_height": front_height},
    )


#: The brush's Coulomb friction (static, dynamic) on whatever it touches:
#: nylon bristles and a lacquered head on a waxed peel, about 0.2 (Drake
#: combines it with the orange's 0.7 / 0.5 to 0.31 / 0.29). The cleared
#: expert (benchmarks/expert_sweep.py --clear_table --first_position 16
#: --positions 32, on diagrams/sweep_narrow.yaml) sweeps 23/32 of held-out layouts 16..47 at the scene's
#: default 0.7 / 0.5, 26/32 at 0.3, 28/32 at 0.2 and at 0.1, 29/32 at 0.05
#: (only this number changed). It does not remove the kick that
#: makes the sweep chaotic: in held-out layout 25 the orange's push-back
#: pitches the wrist 0.065-0.07 rad off the plan either way, and the brush's
#: recovery sends the orange on at 0.43-0.44 m/s, three times the push.
SWEEPER_FRICTION = (0.2, 0.2)


#: The brush's face: flat (0), or a shallow V, concave ahead, each half of
#: the head (bristles and wood) turned this far [deg] about the vertical.
#: Flat, measured (held-out layouts of diagrams/sweep_narrow.yaml, docs/sweeping.md): at 20 degrees the cleared expert swept 29/32 of layouts 16..47
#: and 29/32 of 48..79, flat 28/32 and 27/32 (12 and 30 degrees: 28/32 on
#: 16..47): 3 of 64, inside the 3-6 of 32 a 2 mm shift of the orange flips
#: (benchmarks/expert_sweep.py --clear_table). And the camera sees the V's
#: wings beside the orange during the push, and the box nu picks for the
#: orange moves off the orange's visible pixels (0.03-0.09 normalised image
#: units while the visible box stays within 0.02 of the true centre): along
#: the expert's rollouts of held-out layouts 16..19 the orange's nu lay a
#: median 0.006-0.044 from its true centre with the V (12-37 % of frames more
#: than 0.05 off), 0.004-0.031 flat (1-18 %). Sweep policies trained with the
#: V (SWEEP_RECIPE, seed 3) swept 18, 22, 25, 19 /32 of 16..47 after
#: iterations 1-4 (flat: 24, 16, 19, 17). A heavy brush coasting into a free
#: ball (no arm) does not centre the ball on the V either: met 2 cm off the
#: middle it ends 4 cm off on the other side. A grey V (wood 0.30, 0.32,
#: 0.34) moved nu as far (0.005-0.036, 8-41 %): the wings' shape,
#: not their colour.
SWEEPER_FACE_ANGLE_DEG = 0.0


def make_sweeper(
    name: str = "sweeper",
    *,
    head_length: float = 0.13,
    head_width: float = 0.045,
    bristle_height: float = 0.022,
    head_height: float = 0.018,
    handle_length: float = 0.12,
    handle_radius: float = 0.009,
    face_angle_deg: float = SWEEPER_FACE_ANGLE_DEG,
    mass: float = 0.1,
    rng: np.random.Generator | None = None,
) -> ProceduralObject:
    """A small hand brush: bristles (down), wooden head, handle along -x.

    The brush rests on its bristles; its long side is along y; the head's
    face (+x) lies at x = head_width / 2, the bristles' 15 % of the width
    behind it. At `face_angle_deg` 0 the face is flat (the bristles 95 % of
    the head's length); above, it is a V, concave ahead, whose two halves
    (bristles and wood, each half the head's length) are turned by the
    angle about the middle of the face.
    """
    if min(head_length, head_width, bristle_height, head_height, handle_length, handle_radius) <= 0:
        raise ValueError("all sweeper dimensions must be positive")
    if not 0.0 <= face_angle_deg < 45.0:
        raise ValueError(f"face_angle_deg={face_angle_deg!r} must be in [0, 45)")
    rng = np.random.default_rng(0) if rng is None else rng
    angle, half = np.deg2rad(face_angle_deg), head_length / 2
    parts, collision = [], []
    # (width, flat length, height, centre z, UV rows): bristles below, wood above.
    for width, length, height, z, rows in (
            (head_width * 0.85, head_length * 0.95, bristle_height, bristle_height / 2, (0.0, 0.5)),
            (head_width, head_length, head_height, bristle_height + head_height / 2, (0.5, 1.0))):
        if face_angle_deg == 0.0:
            pieces = [((width, length, height), (0.0, 0.0), 0.0)]
        else:
            pieces = []
            for side in (1.0, -1.0):
                # This half's face runs from the middle of the face (x = width
                # / 2, y = 0) along (sin, side cos) of the angle; the box lies
                # behind it.
                along = np.array([np.sin(angle), side * np.cos(angle)])
                normal = np.array([np.cos(angle), -side * np.sin(angle)])
                xy = np.array([width / 2, 0.0]) + along * half / 2 - normal * width / 2
                pieces.append(((width, half, height), tuple(xy), -side * angle))
        for size, (x, y), yaw in pieces:
            box = remap_uvs(primitives.box(size, center=(0.0, 0.0, 0.0)), (0.0, 1.0), rows)
            parts.append(M.transform(box, rpy=(0.0, 0.0, yaw), xyz=(x, y, z)))
            collision.append(BoxPrimitive(size, (x, y, z), (0.0, 0.0, yaw)))
    pitch = -(np.pi / 2 - np.deg2rad(10.0))
    d = np.array([np.sin(pitch), 0.0, np.cos(pitch)])
    start = np.array([-head_width / 2 + handle_radius, 0.0, bristle_height + head_height * 0.6])
    centre = start + d * handle_length / 2
    handle = M.transform(primitives.cylinder(handle_radius, handle_length, segments=16), rpy=(0.0, pitch, 0.0), xyz=centre)
    parts.append(remap_uvs(handle, (0.0, 1.0), (0.55, 0.95)))
    collision.append(CylinderPrimitive(handle_radius, handle_length, tuple(centre), (0.0, pitch, 0.0)))
    # Texture: bottom half = bristles (fine vertical lines), top half = wood grain.
    h, w = 128, 256
    img = np.zeros((h, w, 3))
    wood = value_noise(rng, (h // 2, w), (2, 24), octaves=3)
    img[: h // 2] = np.array([0.62, 0.42, 0.22]) * (0.8 + 0.2 * wood[..., None])
    lines = rng.uniform(0.6, 1.0, size=w)
    img[h // 2 :] = np.array([0.12, 0.1, 0.08])[None, None, :] * (0.6 + 0.6 * lines[None, :, None])
    return build(
        name, "sweeper", M.merge(parts), (0.62, 0.42, 0.22, 1.0), to_uint8(img), collision, mass,
        params={"head_length": head_length, "head_width": head_width,
                "face_angle_deg": float(face_angle_deg)},
        friction=SWEEPER_FRICTION,
    )
