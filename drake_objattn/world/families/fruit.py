"""Fruit: deformed UV spheres (orange, lime, lemon, apricot) and a revolved
apple, with random bumps (sums of plane waves on directions), fake dimples
in the normals and procedural peel textures."""

from __future__ import annotations

import numpy as np
import trimesh

from drake_objattn.world import mesh as M
from drake_objattn.world import primitives
from drake_objattn.world import profiles as P
from drake_objattn.world.families.base import (
    RGB,
    Primitive,
    ProceduralObject,
    SpherePrimitive,
    build,
    rest_on_table,
)
from drake_objattn.world.textures import to_uint8, value_noise

FRUIT_KINDS = ("orange", "lemon", "lime", "apple", "apricot")
_V_STEM = 0.05  # fruit textures reserve OBJ v in [0, 0.05) for stem colour


def wave_field(rng: np.random.Generator, n: int, freq: float, amp: float):
    """Random smooth scalar field on directions: sum of plane waves.

    Returns ``f(d) -> (value (N,), gradient (N, 3))``.
    """
    k = rng.normal(size=(n, 3))
    k /= np.linalg.norm(k, axis=1, keepdims=True)
    k *= freq * rng.uniform(0.7, 1.3, size=(n, 1))
    phase = rng.uniform(0, 2 * np.pi, size=n)
    a = amp * rng.uniform(0.5, 1.0, size=n) / np.sqrt(n)

    def field(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        arg = d @ k.T + phase
        return np.sin(arg) @ a, (np.cos(arg) * a) @ k

    return field


def _perturb_normals(mesh: trimesh.Trimesh, centre: np.ndarray, field, strength: float) -> trimesh.Trimesh:
    """Bump-map style normal perturbation (fake dimples) by a direction field."""
    d = mesh.vertices - centre
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    _, g = field(d)
    n = mesh.vertex_normals
    g_t = g - (g * n).sum(1, keepdims=True) * n
    return M.make_mesh(mesh.vertices, n - strength * g_t, mesh.faces, M.uvs_of(mesh))


def _fruit_uv_remap(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    uv = M.uvs_of(mesh).copy()
    uv[:, 1] = _V_STEM + (1 - _V_STEM) * uv[:, 1]
    return M.set_uvs(mesh, uv)


def _peel_texture(
    rng: np.random.Generator,
    base: RGB,
    alt: RGB,
    *,
    pores: float = 0.0,
    streaks: float = 0.0,
    blush: RGB | None = None,
    size: tuple[int, int] = (128, 256),
) -> np.ndarray:
    """Peel texture: colour variation + optional pores, vertical streaks, blush."""
    h, w = size
    base_a, alt_a = np.asarray(base), np.asarray(alt)
    t = value_noise(rng, (h, w), (3, 6), octaves=4)
    img = base_a * (1 - 0.6 * t[..., None]) + alt_a * 0.6 * t[..., None]
    if streaks > 0:
        s = value_noise(rng, (h, w), (2, 40), octaves=2)
        img = img * (1 - streaks * s[..., None]) + alt_a * streaks * s[..., None]
    if blush is not None:
        u = np.linspace(0, 1, w, endpoint=False)
        centre = rng.uniform(0, 1)
        du = np.minimum(np.abs(u - centre), 1 - np.abs(u - centre))
        wgt = np.exp(-(du / 0.18) ** 2)[None, :] * (0.4 + 0.6 * value_noise(rng, (h, w), (3, 6)))
        img = img * (1 - 0.7 * wgt[..., None]) + np.asarray(blush) * 0.7 * wgt[..., None]
    if pores > 0:
        dots = rng.random((h, w)) < pores
        img[dots] *= 0.82
    img *= 0.93 + 0.07 * value_noise(rng, (h, w), (16, 32), octaves=1)[..., None]
    img[h - int(np.ceil(_V_STEM * h)) :] = (0.35, 0.24, 0.12)  # stem band (bottom rows)
    return to_uint8(img)


def _jitter_colour(rng: np.random.Generator, rgb: RGB, amount: float = 0.05) -> RGB:
    c = np.clip(np.asarray(rgb) + rng.uniform(-amount, amount, 3), 0, 1)
    return (float(c[0]), float(c[1]), float(c[2]))


def _apple_mesh(rng: np.random.Generator, R: float) -> tuple[trimesh.Trimesh, float]:
    """Apple body (revolved profile with top/bottom dimples, lobes, noise) and its top-pole z."""
    phi = np.linspace(0, np.pi, 33)
    widen = 0.9 + 0.14 * (1 - np.cos(phi)) / 2
    r = R * np.sin(phi) * widen
    z = -R * 0.88 * np.cos(phi)
    z -= 0.22 * R * np.exp(-(((np.pi - phi) / 0.38) ** 2))  # top dimple
    z += 0.1 * R * np.exp(-((phi / 0.3) ** 2))  # bottom dimple
    r[0] = r[-1] = 0.0
    prof = np.stack([r, z], 1)
    body = P.revolve_profile(prof, segments=48, crease_deg=89.0)
    # Lumpy deformation (apples have 5 shallow lobes near the bottom).
    field = wave_field(rng, 6, 3.0, 0.03)
    c = np.array([0.0, 0.0, 0.0])
    d = body.vertices - c
    dn = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    theta = np.arctan2(dn[:, 1], dn[:, 0])
    lobes = 0.025 * np.cos(5 * theta + rng.uniform(0, 2 * np.pi)) * np.clip(-dn[:, 2], 0, 1)
    v = body.vertices * (1 + field(dn)[0] + lobes)[:, None]
    faces = body.faces
    body = M.make_mesh(v, M.compute_vertex_normals(v, faces), faces, M.uvs_of(body))
    z_top = float(z[-1]) * (1 + float(field(np.array([[0.0, 0.0, 1.0]]))[0][0]))
    return body, z_top


#: The round citrus fruit differ only in these numbers (radius [m], peel
#: waves, flattening, mesh rings, pore frequency and normal bump, colours,
#: mass per size_scale^3 [kg]).
_ROUND_CITRUS = {
    "orange": dict(radius=0.038, waves=8, z_ratio=0.95, n_lat=28, n_lon=48, pore_freq=60.0,
                   normal_strength=0.25, colour=(1.0, 0.55, 0.05), dark=(0.95, 0.42, 0.02),
                   pores=0.08, density=0.19),
    "lime": dict(radius=0.025, waves=6, z_ratio=1.05, n_lat=24, n_lon=40, pore_freq=70.0,
                 normal_strength=0.18, colour=(0.35, 0.7, 0.15), dark=(0.2, 0.5, 0.08),
                 pores=0.06, density=0.067),
}


def make_fruit(kind: str, rng: np.random.Generator, name: str | None = None) -> ProceduralObject:
    """A piece of fruit with a procedural peel.

    ``kind`` is one of :data:`FRUIT_KINDS`.  Sizes (diameters): orange ~7.5 cm,
    lemon ~8.5 x 5.8 cm (lies on its side, long axis x), lime ~5 cm,
    apple ~7.5 cm (with stem), apricot ~4.5 cm (with crease).
    """
    if kind not in FRUIT_KINDS:
        raise ValueError(f"fruit kind={kind!r} must be one of {FRUIT_KINDS!r}")
    s = float(rng.uniform(0.92, 1.08))  # size variation
    name = name or kind
    stem: trimesh.Trimesh | None = None
    if kind in _ROUND_CITRUS:
        c = _ROUND_CITRUS[kind]
        R = c["radius"] * s
        field = wave_field(rng, c["waves"], 2.5, 0.02)
        mesh = P.uv_sphere(R, radii=(R, R, c["z_ratio"] * R), n_lat=c["n_lat"], n_lon=c["n_lon"],
                           radial_fn=lambda d: field(d)[0])
        mesh = _perturb_normals(mesh, np.zeros(3), wave_field(rng, 40, c["pore_freq"], 1.0 / c["pore_freq"]),
                                c["normal_strength"])
        tex = _peel_texture(rng, _jitter_colour(rng, c["colour"]), c["dark"], pores=c["pores"])
        rgba, mass = (*c["colour"], 1.0), c["density"] * s**3
    elif kind == "lemon":
        a, b = 0.0425 * s, 0.029 * s
        field = wave_field(rng, 6, 2.5, 0.015)

        def lemon_fn(d: np.ndarray) -> np.ndarray:
            tip = np.exp(-(1 - np.abs(d[:, 2])) / 0.04)  # pointed ends
            return 0.16 * tip + field(d)[0]

        mesh = P.uv_sphere(1.0, radii=(b, b, a * 0.86), n_lat=32, n_lon=40, radial_fn=lemon_fn)
        mesh = _perturb_normals(mesh, np.zeros(3), wave_field(rng, 40, 60.0, 1.0 / 60.0), 0.2)
        mesh = M.transform(mesh, rpy=(0.0, np.pi / 2, 0.0))  # long axis along x
        tex = _peel_texture(rng, _jitter_colour(rng, (0.98, 0.88, 0.15)), (0.9, 0.75, 0.05), pores=0.07)
        rgba, mass = (0.98, 0.88, 0.15, 1.0), 0.11 * s**3
    elif kind == "apricot":
        R = 0.0225 * s
        field = wave_field(rng, 5, 2.0, 0.02)

        def apricot_fn(d: np.ndarray) -> np.ndarray:
            crease = 0.07 * np.exp(-((d[:, 1] / 0.12) ** 2)) * np.clip(d[:, 0] + 0.3, 0, 1)
            return field(d)[0] - crease

        mesh = P.uv_sphere(R, radii=(R, 0.95 * R, 1.05 * R), n_lat=24, n_lon=40, radial_fn=apricot_fn)
        tex = _peel_texture(
            rng, _jitter_colour(rng, (0.98, 0.62, 0.2)), (0.95, 0.72, 0.3), blush=(0.85, 0.3, 0.1)
        )
        rgba, mass = (0.98, 0.62, 0.2, 1.0), 0.045 * s**3
    else:  # apple
        R = 0.037 * s
        mesh, z_top = _apple_mesh(rng, R)
        red = rng.uniform() < 0.7
        base = (0.8, 0.1, 0.1) if red else (0.55, 0.8, 0.2)
        alt = (0.95, 0.75, 0.25) if red else (0.85, 0.85, 0.3)
        tex = _peel_texture(rng, _jitter_colour(rng, base), alt, pores=0.01, streaks=0.35)
        rgba, mass = (*base, 1.0), 0.18 * s**3
        tilt = rng.uniform(-0.25, 0.25, 2)
        stem = M.transform(
            primitives.cylinder(0.0022, 0.02, segments=8, center=(0, 0, 0.01)),
            rpy=(tilt[0], tilt[1], 0.0),
            xyz=(0, 0, z_top - 0.004),
        )
        stem = M.set_uvs(stem, (0.5, 0.5 * _V_STEM))
    mesh = _fruit_uv_remap(mesh)
    if stem is not None:
        mesh = M.merge([mesh, stem])
    mesh, dz = rest_on_table(mesh)
    # Collision: spheres that touch z = 0 where the mesh does.
    if kind == "lemon":
        collision: list[Primitive] = [
            SpherePrimitive(dz, (0.0, 0.0, dz)),
            SpherePrimitive(0.6 * dz, (0.45 * a, 0.0, dz)),
            SpherePrimitive(0.6 * dz, (-0.45 * a, 0.0, dz)),
        ]
    else:
        collision = [SpherePrimitive(dz, (0.0, 0.0, dz))]
    lo, hi = mesh.bounds
    return build(
        name, "fruit", mesh, rgba, tex, collision, mass,
        params={"kind": kind, "size_scale": s, "extent": tuple((hi - lo).tolist())},
    )

