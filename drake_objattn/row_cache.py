"""The paper table's row cache: what a row reads (`row_inputs`: the files
its command names and what those name in turn, each by its SHA-256) and the
code it ran with (`code_version`); a cached row is reused only while both
and its command are unchanged (`cached`). `incomplete` says why a row's JSON
falls short of what it asked for."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from drake_objattn.paper_rows import Row

ROWS_DIR = Path("docs/results/rows")


#: Options whose value is an input file of a row's command.
FILE_OPTIONS = ("--policy", "--attention", "--scenario_file", "--rawpixels", "--init", "--demos",
                "--weights")


#: The scenario `objattn evaluate` reads without --scenario_file.
DEFAULT_SCENARIO = "diagrams/pour.yaml"


#: Suffixes of the files a scenario YAML or a model's metadata may name.
_NAMED_SUFFIXES = (".pt", ".yaml", ".obj", ".glb", ".gltf", ".ply", ".stl", ".vtk", ".png",
                   ".jpg", ".sdf", ".urdf")


def code_version() -> dict:
    """The code a row was measured with: the package's version (bumped by a
    change that alters outcomes; a pure refactor keeps it) and the versions
    of the simulator and the network library."""
    from importlib.metadata import PackageNotFoundError, version

    import drake_objattn

    out = {"drake_objattn": drake_objattn.__version__}
    for dist in ("drake", "torch"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = None
    return out


def _strings(value):
    if isinstance(value, str):
        yield value
    elif isinstance(value, dict):
        for v in value.values():
            yield from _strings(v)
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _strings(v)


def _named_files(path: Path, root: Path) -> list[Path]:
    """Files that the YAML or model file `path` names: a scenario's meshes
    (the whole folder of each, its textures and materials with it), the
    attention file a policy's metadata names."""
    from drake_objattn.cache_paths import resolve_cache_path

    if path.suffix == ".yaml":
        import yaml

        try:
            data = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError):
            return []
    elif path.suffix == ".pt":
        import torch

        try:
            data = torch.load(path, map_location="cpu", weights_only=False)
        except Exception:  # noqa: BLE001 - an unreadable file hashes as it is
            return []
        data = {k: v for k, v in data.items() if not hasattr(v, "shape")} \
            if isinstance(data, dict) else {}
    else:
        return []
    out = []
    for text in _strings(data):
        if not text.lower().endswith(_NAMED_SUFFIXES) or "\n" in text:
            continue
        cached = resolve_cache_path(text)
        candidates = [cached] if cached is not None else [root / text, path.parent / text]
        found = next((c for c in candidates if c.is_file()), None)
        if found is None:
            continue
        if found.suffix in (".pt", ".yaml"):
            out.append(found)
        else:  # a mesh: its folder's materials and textures with it
            out.extend(sorted(p for p in found.parent.iterdir() if p.is_file()))
    return out


_FACTS: dict = {}  # (path, size, mtime) -> (sha256, named files): one read per file and run


def _file_facts(path: Path, root: Path) -> tuple:
    stat = path.stat()
    key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns)
    if key not in _FACTS:
        _FACTS[key] = (content_digest(path), _named_files(path, root))
    return _FACTS[key]


def content_digest(path: Path) -> str:
    """SHA-256 of the file; of a model file (.pt), of its content without its
    provenance (extra["made_by"]), so that stamping where a file came from
    does not count as a new model (torch.save of the same content gives the
    same bytes)."""
    import hashlib

    data = Path(path).read_bytes()
    if Path(path).suffix == ".pt":
        import io

        import torch

        try:
            payload = torch.load(io.BytesIO(data), map_location="cpu", weights_only=False)
        except Exception:  # noqa: BLE001 - an unreadable file hashes as it is
            payload = None
        if isinstance(payload, dict) and isinstance(payload.get("extra"), dict) \
                and "made_by" in payload["extra"]:
            payload["extra"] = {k: v for k, v in payload["extra"].items() if k != "made_by"}
            buf = io.BytesIO()
            torch.save(payload, buf)
            data = buf.getvalue()
    return hashlib.sha256(data).hexdigest()


def row_inputs(row: Row, root: Path) -> dict:
    """{file: SHA-256} of every file `row` reads: those its command's
    FILE_OPTIONS name (the default scenario of `evaluate` when none is
    named), its `needs` and `inputs`, and what those name in turn
    (_named_files). A missing file hashes as "missing"."""
    argv = list(row.command)
    todo = [*row.needs, *row.inputs]
    todo += [argv[i + 1] for i, a in enumerate(argv[:-1]) if a in FILE_OPTIONS]
    if "evaluate" in argv and "--scenario_file" not in argv:
        todo.append(DEFAULT_SCENARIO)
    seen: dict = {}
    queue = [Path(t) if Path(t).is_absolute() else root / t for t in todo]
    while queue:
        path = queue.pop()
        try:
            key = str(path.resolve().relative_to(root.resolve()))
        except ValueError:  # outside the checkout (the mesh cache): by its place there
            from drake_objattn.cache_paths import cache_root, foreign_dir

            key = str(path)
            for base, name in ((foreign_dir(), "cache:foreign"), (cache_root(), "cache:")):
                try:
                    key = f"{name}/{path.resolve().relative_to(base.resolve())}"
                    break
                except ValueError:
                    continue
        if key in seen:
            continue
        if not path.is_file():
            seen[key] = "missing"
            continue
        digest, named = _file_facts(path, root)
        seen[key] = digest
        queue.extend(named)
    return dict(sorted(seen.items()))


def incomplete(result: dict) -> str | None:
    """Why a row's JSON is short of what it asked for (a failed job, a cell
    with fewer rollouts than its positions), or None."""
    failed = [f for f in _find(result, "failed_jobs") if f]
    if failed:
        return f"{sum(len(f) for f in failed)} rollout job(s) failed: {failed[0][0]}"
    for part in _dicts(result):
        if "cells" in part and isinstance(part.get("positions"), int):
            if isinstance(part.get("overall"), dict):
                # a sweep's rollouts split by the fruit drawn (lemon, lime): the
                # variants' cells share the positions, the whole holds them all
                shared = sum(c.get("n") or 0 for c in part["cells"].values()
                             if isinstance(c, dict))
                if part["overall"].get("n") != part["positions"] or shared != part["positions"]:
                    return (f"cells {', '.join(part['cells'])} hold {shared} rollouts (all: "
                            f"{part['overall'].get('n')}), the row asked for {part['positions']}")
                continue
            for name, cell in part["cells"].items():
                if isinstance(cell, dict) and cell.get("n") != part["positions"]:
                    return (f"cell {name!r} holds {cell.get('n')} rollouts, the row asked for "
                            f"{part['positions']}")
    mesh = result.get("policy")  # benchmarks/mesh_vs_preset_mug.py: per mug (evaluate: a path)
    if isinstance(result.get("positions"), int) and isinstance(mesh, dict):
        for name, entry in mesh.items():
            cell = entry.get("mesh") if isinstance(entry, dict) else None
            if cell is not None and cell.get("n") != result["positions"]:
                return (f"mesh mug {name!r} holds {cell.get('n')} rollouts, the row asked for "
                        f"{result['positions']}")
    return None


def _dicts(value):
    if isinstance(value, dict):
        yield value
        for v in value.values():
            yield from _dicts(v)
    elif isinstance(value, list):
        for v in value:
            yield from _dicts(v)


def _find(value, key: str):
    for part in _dicts(value):
        if key in part:
            yield part[key]


def git_commit(root: Path) -> str:
    """HEAD's hash, '+dirty' when tracked files under drake_objattn/, diagrams/,
    benchmarks/, policies/ or attention/ differ from it; 'unknown' outside git."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--",
                                "drake_objattn", "diagrams", "benchmarks", "policies",
                                "attention"], cwd=root, capture_output=True, text=True,
                               check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def cached(root: Path, row: Row, inputs: dict | None = None, *,
           any_code_version: bool = False) -> dict | None:
    """The row's cache entry while its command, input hashes (`inputs`, else
    row_inputs) and code version are those of today; else None. With
    `any_code_version` an entry measured by another code version on the same
    inputs is returned too (the table shows it as such until re-measured)."""
    path = root / ROWS_DIR / f"{row.key}.json"
    if not path.is_file():
        return None
    try:
        entry = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    if entry.get("command") != list(row.command):
        return None
    if not any_code_version and entry.get("code_version") != code_version():
        return None
    return entry if entry.get("inputs") == (inputs or row_inputs(row, root)) else None
