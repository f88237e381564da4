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
    os.environ.setdefault("DRAKE_OBJATTN_CACHE", str(_shared_dir(tmp_path_factory, "cache")))


def _shared_dir(tmp_path_factory, name: str) -> Path:
    """A scratch folder of this test run that pytest-xdist's workers share
    (their base folders are siblings), so a mesh one worker decomposed is
    not decomposed again by the other; the cache writes atomically."""
    base = tmp_path_factory.getbasetemp()
    folder = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / name
    folder.mkdir(parents=True, exist_ok=True)
    return folder


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread_per_xdist_worker():
    """Under pytest-xdist (the README's test command runs one worker per
    core) each worker keeps torch to one intra-op thread, so the workers do
    not fight over the cores; a test that sets threads restores them."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        import torch

        torch.set_num_threads(1)


def require_foreign_meshes(path: Path | None = None) -> None:
    """Skips (fails when CI=true) a test that needs the meshes of
    scripts/fetch_foreign_objects.sh when they are not fetched; `path`: only
    when that scenario file names one (cache:foreign/...)."""
    from drake_objattn.cache_paths import foreign_dir, resolve_cache_path

    if path is not None and "cache:foreign/" not in Path(path).read_text():
        return
    names = ("bottle", "bread", "can", "cereal", "lemon", "milk")
    missing = [n for n in names if not resolve_cache_path(f"cache:foreign/{n}/{n}.obj").is_file()]
    if missing:
        message = (f"foreign meshes {missing} not in {foreign_dir()}: run "
                   f"bash scripts/fetch_foreign_objects.sh")
        if os.environ.get("CI") == "true":
            pytest.fail(message)
        pytest.skip(message)


def ray_or_skip() -> None:
    """Skips a test when Ray (the distributed extra) is not installed; fails
    it under CI=true, where scripts/setup.sh installs it."""
    try:
        import ray  # noqa: F401
    except ImportError:
        if os.environ.get("CI") == "true":
            pytest.fail("ray is not importable under CI=true: scripts/setup.sh installs "
                        ".[test,distributed]")
        pytest.skip("ray is not installed (pip install .[distributed])")


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (`--dist loadgroup`) each test file runs in one
    worker, as `--dist loadfile` would, so a module-scoped fixture (the
    bad-input cases, a trained model, a built diagram) is computed once, not
    once per worker; files that must share a worker name a common
    `xdist_group` (the Ray tests)."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
