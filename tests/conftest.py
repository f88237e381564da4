import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DIAGRAMS = ROOT / "diagrams"


@pytest.fixture(autouse=True, scope="session")
def _mesh_cache(tmp_path_factory):
    """Generated meshes go to a per-session cache, not the user's home; the
    fetched foreign meshes (scripts/fetch_foreign_objects.sh) are read from
    where the fetch put them (the cache as it was before this session's)."""
    from drake_objattn.cache_paths import foreign_dir

    os.environ.setdefault("DRAKE_OBJATTN_FOREIGN", str(foreign_dir()))
    os.environ.setdefault("DRAKE_OBJATTN_CACHE", str(tmp_path_factory.mktemp("cache")))
