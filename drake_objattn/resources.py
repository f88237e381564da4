"""Where the files shipped with drake_objattn are: the one place that knows.

The repository keeps them in top-level folders, ``models/pr2/`` (the PR2
facts table), ``models/perception/`` (the trained region proposer) and
``diagrams/`` (the scenario YAML files). Two layouts reach them:

* **Installed wheel** (``pip install .`` or from an index): setuptools copies
  those folders into the package as ``drake_objattn/_data/pr2``,
  ``drake_objattn/_data/perception`` and ``drake_objattn/_data/diagrams``
  (the ``package-dir`` / ``package-data`` tables of pyproject.toml).
* **Source checkout** (``pip install -e .``, or a checkout on ``sys.path``):
  no ``_data`` folder exists; the repository's own folders beside the
  package are used, so edits to them take effect at once.

The installed copy is preferred when it exists. Every other module asks this
one (never ``Path(__file__).parents[N]``). Paths a user types on the command
line (``--policy policies/pour.pt``, ``--scenario_file diagrams/pour.yaml``)
are not looked up here: they stay relative to the working directory.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "DataFileNotFoundError",
    "data_dir",
    "pr2_models_dir",
    "pr2_facts_path",
    "perception_models_dir",
    "region_proposer_path",
    "diagrams_dir",
    "scenario_path",
    "scenario_names",
]

_PACKAGE = Path(__file__).resolve().parent
#: Installed layout: package data folder name -> its folder in the repository.
_INSTALLED = _PACKAGE / "_data"
_REPO_FOLDERS = {
    "pr2": ("models", "pr2"),
    "perception": ("models", "perception"),
    "diagrams": ("diagrams",),
}


class DataFileNotFoundError(FileNotFoundError):
    """A shipped file is missing from both the installed and the source layout."""


def data_dir(name: str) -> Path:
    """The folder of shipped files ``name`` ("pr2", "perception" or "diagrams")."""
    if name not in _REPO_FOLDERS:
        raise ValueError(f"unknown data folder {name!r}; choose from {', '.join(_REPO_FOLDERS)}")
    installed = _INSTALLED / name
    if installed.is_dir():
        return installed
    source = _PACKAGE.parent.joinpath(*_REPO_FOLDERS[name])
    if source.is_dir():
        return source
    raise DataFileNotFoundError(
        f"drake_objattn's {name!r} data is missing: looked in {installed} (installed wheel) "
        f"and {source} (source checkout); reinstall the package")


def _file(folder: str, filename: str) -> Path:
    path = data_dir(folder) / filename
    if not path.is_file():
        raise DataFileNotFoundError(f"shipped file {filename!r} not found in {path.parent}")
    return path


def pr2_models_dir() -> Path:
    """Folder of the PR2 model facts (repository: models/pr2/)."""
    return data_dir("pr2")


def pr2_facts_path() -> Path:
    """The PR2 facts table (repository: models/pr2/pr2_facts.yaml)."""
    return _file("pr2", "pr2_facts.yaml")


def perception_models_dir() -> Path:
    """Folder of the trained perception models (repository: models/perception/)."""
    return data_dir("perception")


def region_proposer_path() -> Path:
    """The shipped region proposer weights (repository: models/perception/region_proposer.pt)."""
    return _file("perception", "region_proposer.pt")


def diagrams_dir() -> Path:
    """Folder of the shipped scenario files (repository: diagrams/)."""
    return data_dir("diagrams")


def scenario_names() -> list[str]:
    """Names of the shipped scenarios, e.g. ["eval_citrus", ..., "sweep_citrus"]."""
    return sorted(p.stem for p in diagrams_dir().glob("*.yaml"))


def scenario_path(name: str = "pour") -> Path:
    """A shipped scenario file by name: "pour" or "pour.yaml" -> diagrams/pour.yaml."""
    stem = name[:-5] if name.endswith(".yaml") else name
    if not stem or "/" in stem or "\\" in stem:
        raise ValueError(f"scenario name {name!r} is a bare name like 'pour', not a path")
    path = diagrams_dir() / f"{stem}.yaml"
    if not path.is_file():
        raise DataFileNotFoundError(f"no shipped scenario {name!r}; shipped: "
                                    f"{', '.join(scenario_names())}")
    return path
