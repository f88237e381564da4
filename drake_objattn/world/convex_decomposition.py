"""Collision geometry of a user mesh: convex parts from CoACD, cached.

Drake treats a `Mesh` or `Convex` in the proximity role as its convex hull,
so a concave object (a mug, a bowl) needs one convex geometry per piece of
a convex decomposition to keep its cavity open. CoACD (Wei et al. 2022,
PyPI `coacd`) computes the pieces; each is written as an OBJ and registered
as a `Convex` by world/objects.py.

The parts of a mesh are computed once and cached under
mesh_cache_dir()/convex/<stem>_<key>/, the key hashing the mesh's vertices
and faces, the scale and every CoACD option, so a changed option never reuses
stale parts. CoACD is seeded (DecompositionOptions.seed), so the same input
gives the same parts. A new decomposition is logged once (WARNING, so it shows
without logging configured) with its part count, time and folder.

Measured here (2 shared cores, defaults below): a 1656-face procedural mug
in 16 parts in 4-7 s with its cavity fully open; the robosuite can in 8
parts in 15 s. A solid that fills at least NEARLY_CONVEX of its hull's
volume is given the hull as its one part without running CoACD: the
robosuite bread (96 % of its hull) took CoACD 211 s for 7 parts.

A closed container's walls are cut, not searched (DecompositionOptions
.container_columns > 0, world/convex_cuts.py `container_columns`): the mesh is cut once just
above its cavity's floor, both parts into vertical columns on a square
grid, and each piece is collided as its hull. A thin wall's piece in a
column is nearly convex (a curved wall's hull bridges its arc by
width^2 / 8r: 0.5 mm for 1 cm at r = 2.5 cm), and its hull keeps the
wall's height and its rim's rounded lip. CoACD's pieces did neither: our
tall mug exported as a mesh caught 4.0 of 8 almonds dropped over it (32
parts at 0.02; 4.6 at 64; its preset with the visual's rounded rim: 4.9),
and poured into by the shipped policy at 48 held-out positions 6.44 per
pour. As 1 cm columns: 4.3 dropped (9 of 10 drops within one almond of the
preset's), 7.33 per pour, as its preset (benchmarks/mesh_vs_preset_mug.py).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from drake_objattn.cache_paths import mesh_cache_dir
from drake_objattn.world.convex_cuts import (
    COLUMNS_REVISION,
    SUPPORT_BAND,
    SUPPORT_MIN_SIZE,
    container_columns,
    quarter_support_parts,
)
from drake_objattn.world.solid import closed_solid, is_closed

LOGGER = logging.getLogger(__name__)

#: A closed solid filling at least this fraction of its convex hull's volume
#: is collided as its hull (one part).
NEARLY_CONVEX = 0.93


@dataclasses.dataclass(frozen=True)
class DecompositionOptions:
    """CoACD's knobs (names as in `coacd.run_coacd`), chosen for speed."""

    # Concavity threshold (relative to the mesh's size): lower = more parts.
    threshold: float = 0.05
    # At most this many parts (CoACD merges the closest ones down to it).
    max_convex_hull: int = 16
    # Monte-Carlo tree search effort and surface sampling of the cut search
    # (CoACD's defaults 150, 20, 2000 took 67 s for a mug, these 4-7 s).
    mcts_iterations: int = 40
    mcts_nodes: int = 10
    resolution: int = 1000
    # Voxel resolution of CoACD's manifold remeshing, used only for meshes
    # that are not closed (a closed mesh is decomposed as it is).
    preprocess_resolution: int = 30
    # CoACD's random seed.
    seed: int = 0
    # > 0: a container cut into columns this wide [m] above and below its
    # cavity's floor, each piece its hull (`container_columns`), instead of
    # CoACD. Only for a closed mesh: the hull of a column of a surface with
    # no thickness has no volume (an open one goes to CoACD, which remeshes it).
    container_columns: float = 0.0

    def validate(self) -> None:
        if not 0.01 <= self.threshold <= 1.0:
            raise ValueError(f"decomposition threshold={self.threshold!r} must be in [0.01, 1]")
        if not 1 <= self.max_convex_hull <= 64:
            raise ValueError(f"max_convex_hull={self.max_convex_hull!r} must be in [1, 64]")
        if not (self.container_columns == 0 or 0.002 <= self.container_columns <= 0.1):
            raise ValueError(f"container_columns={self.container_columns!r} must be 0 or in "
                             "[0.002, 0.1] m")

    def cache_key(self) -> dict:
        """The options that make a decomposition what it is (a zero
        container_columns is left out, so parts cached before it existed
        stay valid)."""
        key = dataclasses.asdict(self)
        if not self.container_columns:
            key.pop("container_columns")
        else:
            key["columns_revision"] = COLUMNS_REVISION
        return key


@dataclasses.dataclass(frozen=True)
class ConvexParts:
    """The convex pieces of one mesh, as OBJ files in the mesh's (scaled) frame."""

    paths: tuple[Path, ...]
    folder: Path
    seconds: float  # time CoACD took when the parts were computed
    method: str  # "coacd" or "hull" (nearly convex: its hull as the one part)


def convex_parts(mesh, *, scale: float, stem: str,
                 options: DecompositionOptions = DecompositionOptions()) -> ConvexParts:
    """The convex decomposition of `mesh` (trimesh.Trimesh) at `scale`, from
    the cache or computed now (see the module docstring)."""
    options.validate()
    solid = closed_solid(mesh, scale)
    if len(solid.faces) == 0:
        raise ValueError(f"mesh {stem!r} has no faces to decompose")
    digest = hashlib.sha1()
    digest.update(np.ascontiguousarray(solid.vertices, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(solid.faces, dtype=np.int64).tobytes())
    digest.update(json.dumps({"scale": float(scale), "nearly_convex": NEARLY_CONVEX,
                              "support": [SUPPORT_BAND, SUPPORT_MIN_SIZE],
                              **options.cache_key()}, sort_keys=True).encode())
    folder = mesh_cache_dir() / "convex" / f"{stem}_{digest.hexdigest()[:16]}"
    if not (folder / "parts.json").is_file():
        try:
            _compute_into(folder, solid, options)
        except ValueError as e:
            raise ValueError(f"mesh {stem!r}: {e}") from e
    meta = json.loads((folder / "parts.json").read_text())
    return ConvexParts(paths=tuple(folder / name for name in meta["parts"]), folder=folder,
                       seconds=float(meta["seconds"]), method=meta["method"])


def _compute_into(folder: Path, solid, options: DecompositionOptions) -> None:
    """Decomposes `solid` and writes parts + parts.json into `folder`
    atomically (a temp folder renamed into place)."""
    start = time.perf_counter()
    closed = is_closed(solid)
    filled = (solid.volume / solid.convex_hull.volume
              if closed and solid.convex_hull.volume > 0 else 0.0)
    if options.container_columns > 0 and closed:
        pieces, method = container_columns(solid, options.container_columns), "columns"
    elif filled >= NEARLY_CONVEX:
        pieces, method = [(solid.convex_hull.vertices, solid.convex_hull.faces)], "hull"
    else:
        pieces, method = _run_coacd(solid, options, closed=closed), "coacd"
    pieces = quarter_support_parts(pieces)
    seconds = time.perf_counter() - start
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}_", dir=folder.parent))
    try:
        names = []
        for i, (vertices, faces) in enumerate(pieces):
            name = f"part_{i:02d}.obj"
            _write_plain_obj(tmp / name, vertices, faces)
            names.append(name)
        (tmp / "parts.json").write_text(json.dumps({
            "parts": names, "method": method, "seconds": round(seconds, 3),
            "filled_fraction_of_hull": round(float(filled), 4),
            "options": dataclasses.asdict(options)}, indent=1))
        try:
            tmp.rename(folder)
        except OSError:  # another process wrote the same parts first
            return
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    LOGGER.warning("convex decomposition (%s): %d part(s) in %.1f s, cached in %s",
                   method, len(names), seconds, folder)


def run_in_child(fn, *args):
    """fn(*args) in a process of its own (executor.map_jobs, isolated): a
    crash there (CoACD segfaults on some meshes and settings) becomes a
    ValueError here instead of killing us, and the process ends with the
    call, so no later job runs beside the library it loaded."""
    from drake_objattn import executor

    (result,) = executor.map_jobs(_apply, [(fn, args)], executor="spawn", retries=0,
                                  isolated=True)
    if isinstance(result, executor.JobFailure):
        raise ValueError(f"{getattr(fn, '__name__', fn)} crashed its process ({result.reason})")
    return result


def _apply(job):
    fn, args = job
    return fn(*args)


def _coacd_parts(vertices: np.ndarray, faces: np.ndarray, kwargs: dict) -> list:
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(vertices, faces), **kwargs)
    return [(np.asarray(v, dtype=float), np.asarray(f)) for v, f in parts]


def _run_coacd(solid, options: DecompositionOptions, *, closed: bool) -> list[tuple[np.ndarray, np.ndarray]]:
    kwargs = dict(threshold=options.threshold, max_convex_hull=options.max_convex_hull,
                  preprocess_mode="off" if closed else "on",
                  preprocess_resolution=options.preprocess_resolution,
                  resolution=options.resolution, mcts_nodes=options.mcts_nodes,
                  mcts_iterations=options.mcts_iterations, seed=options.seed)
    try:
        parts = run_in_child(_coacd_parts, np.asarray(solid.vertices, dtype=float),
                             np.asarray(solid.faces), kwargs)
    except ValueError as e:
        raise ValueError(f"CoACD crashed on it at decomposition_threshold {options.threshold:g}, "
                         f"max_convex_parts {options.max_convex_hull}; try other values, or "
                         "collision: hull") from e
    parts = [(v, f) for v, f in parts if len(f) >= 4]
    if not parts:
        raise ValueError("CoACD returned no convex part with volume")
    return parts


def _write_plain_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    lines = [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
