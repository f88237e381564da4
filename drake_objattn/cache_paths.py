"""Where the project keeps generated and fetched files, outside the repository.

- cache_root(): $DRAKE_OBJATTN_CACHE, else ~/.cache/drake_objattn.
- mesh_cache_dir(): the generated meshes and their convex parts, in cache_root().
- foreign_dir(): meshes nobody on the project made, put there by
  scripts/fetch_foreign_objects.sh: $DRAKE_OBJATTN_FOREIGN, else
  cache_root()/foreign.

A scenario names a fetched file as ``cache:foreign/<name>/<name>.obj``
(resolve_cache_path), so the committed YAML works on any machine once the
fetch script has run.
"""

from __future__ import annotations

import os
from pathlib import Path

#: Prefix of a scenario path that lives in the cache, not beside the YAML.
CACHE_PREFIX = "cache:"


def cache_root() -> Path:
    """$DRAKE_OBJATTN_CACHE, else ~/.cache/drake_objattn (not created)."""
    root = os.environ.get("DRAKE_OBJATTN_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "drake_objattn"


def mesh_cache_dir() -> Path:
    """Where generated meshes live: cache_root()/meshes (created)."""
    path = cache_root() / "meshes"
    path.mkdir(parents=True, exist_ok=True)
    return path


def foreign_dir() -> Path:
    """$DRAKE_OBJATTN_FOREIGN, else cache_root()/foreign (not created)."""
    explicit = os.environ.get("DRAKE_OBJATTN_FOREIGN")
    return Path(explicit) if explicit else cache_root() / "foreign"


def resolve_cache_path(path: str) -> Path | None:
    """The file a ``cache:...`` path names (``cache:foreign/...`` lives in
    foreign_dir(), anything else in cache_root()); None for other paths."""
    if not path.startswith(CACHE_PREFIX):
        return None
    rest = Path(path[len(CACHE_PREFIX):].lstrip("/"))
    if ".." in rest.parts or not rest.parts:
        raise ValueError(f"path {path!r}: a cache path needs a name and may not contain '..'")
    if rest.parts[0] == "foreign":
        return foreign_dir().joinpath(*rest.parts[1:])
    return cache_root() / rest
