import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DIAGRAMS = ROOT / "diagrams"


@pytest.fixture(autouse=True, scope="session")
def _mesh_cache(tmp_path_factory):
    """Generated meshes go to a per-session cache, not the user's home."""
    os.environ.setdefault("DRAKE_OBJATTN_CACHE", str(tmp_path_factory.mktemp("cache")))
