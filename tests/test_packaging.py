"""Packaging: every third-party import of drake_objattn is a declared
dependency, every subpackage and shipped file goes into the wheel, and
drake_objattn.resources finds the shipped files.

The import check parses each module with `ast` (imports inside functions
included), maps import names to distributions with
importlib.metadata.packages_distributions(), and compares them with
[project] dependencies of pyproject.toml. An import guarded by
`try: ... except ImportError` may instead be covered by an optional extra.
The full check of a plain install (fresh venv, `pip install .`, objattn run
from an empty directory) is scripts/check_plain_install.sh: it takes minutes.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib.metadata
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from conftest import ROOT

PACKAGE = "drake_objattn"
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def _normalise(name: str) -> str:
    """PEP 503 name: case and runs of -_. do not matter."""
    return re.sub(r"[-_.]+", "-", name).lower()


def _requirement_name(requirement: str) -> str:
    match = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", requirement)
    assert match, f"cannot read a distribution name from {requirement!r}"
    return _normalise(match.group(1))


def declared_distributions(pyproject: dict) -> tuple[set[str], set[str]]:
    """(required, optional): normalised names of [project] dependencies and of
    all optional-dependencies extras."""
    project = pyproject["project"]
    required = {_requirement_name(r) for r in project.get("dependencies", [])}
    optional = {_requirement_name(r) for reqs in project.get("optional-dependencies", {}).values()
                for r in reqs}
    return required, optional


@dataclasses.dataclass(frozen=True)
class ImportSite:
    module: str  # top-level import name, e.g. "cv2"
    file: str
    line: int
    guarded: bool  # inside `try:` whose handler catches ImportError


def _catches_import_error(handler: ast.ExceptHandler) -> bool:
    if handler.type is None:
        return True
    names = handler.type.elts if isinstance(handler.type, ast.Tuple) else [handler.type]
    return any(isinstance(n, ast.Name) and n.id in ("ImportError", "ModuleNotFoundError",
                                                    "Exception", "BaseException")
               for n in names)


def import_sites(package_dir: Path, own: str) -> list[ImportSite]:
    """Every absolute import of a module outside the standard library and
    outside `own`, in every .py file under `package_dir`."""
    sites = []
    for path in sorted(package_dir.rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        guarded_nodes = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Try) and any(_catches_import_error(h) for h in node.handlers):
                for stmt in node.body:
                    guarded_nodes.update(id(n) for n in ast.walk(stmt))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top == own or top in sys.stdlib_module_names or top == "__future__":
                    continue
                sites.append(ImportSite(top, str(path.relative_to(package_dir.parent)),
                                        node.lineno, id(node) in guarded_nodes))
    return sites


def undeclared_imports(sites: list[ImportSite], pyproject: dict,
                       distributions: dict[str, list[str]] | None = None) -> list[str]:
    """One message per import whose distribution is not declared (or, for a
    guarded import, not declared as required or optional)."""
    distributions = (importlib.metadata.packages_distributions() if distributions is None
                     else distributions)
    required, optional = declared_distributions(pyproject)
    problems = []
    for site in sites:
        dists = {_normalise(d) for d in distributions.get(site.module, [])}
        where = f"{site.file}:{site.line}: import {site.module}"
        if not dists:
            problems.append(f"{where}: no installed distribution provides it")
        elif not dists & required and not (site.guarded and dists & optional):
            problems.append(f"{where}: from {', '.join(sorted(dists))}, which is not in "
                            "[project] dependencies"
                            + (" or an extra" if site.guarded else ""))
    return problems


# -- the checker itself ------------------------------------------------------

SYNTHETIC = '''
import os
import numpy as np
from yaml import safe_load
from . import sibling
from mypkg.sub import thing

def f():
    import undeclared_dist_xyz.sub
    from undeclared_other import x

try:
    import selenium
except ImportError:
    selenium = None
'''


def test_checker_flags_an_undeclared_import(tmp_path):
    pkg = tmp_path / "mypkg"
    pkg.mkdir()
    (pkg / "mod.py").write_text(SYNTHETIC)
    sites = import_sites(pkg, "mypkg")
    assert [(s.module, s.guarded) for s in sites] == [
        ("numpy", False), ("yaml", False), ("undeclared_dist_xyz", False),
        ("undeclared_other", False), ("selenium", True)]
    dists = {"numpy": ["numpy"], "yaml": ["PyYAML"], "undeclared_other": ["Other-Dist"],
             "selenium": ["selenium"]}
    pyproject = {"project": {"dependencies": ["numpy>=1", "pyyaml"],
                             "optional-dependencies": {"test": ["selenium"]}}}
    problems = undeclared_imports(sites, pyproject, dists)
    assert len(problems) == 2, problems
    assert "import undeclared_dist_xyz: no installed distribution" in problems[0]
    assert "import undeclared_other: from other-dist, which is not in" in problems[1]
    # The guarded selenium import is fine as an extra; unguarded it is not.
    unguarded = [dataclasses.replace(s, guarded=False) for s in sites if s.module == "selenium"]
    assert undeclared_imports(unguarded, pyproject, dists) == [
        "mypkg/mod.py:13: import selenium: from selenium, which is not in [project] dependencies"]


def test_every_third_party_import_is_a_declared_dependency():
    sites = import_sites(ROOT / PACKAGE, PACKAGE)
    assert {"torch", "pydrake", "cv2", "scipy", "yaml"} <= {s.module for s in sites}
    problems = undeclared_imports(sites, PYPROJECT)
    assert not problems, "\n".join(problems)


# -- what goes into the wheel --------------------------------------------------

def test_every_subpackage_is_listed_in_pyproject():
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    on_disk = {".".join(p.parent.relative_to(ROOT).parts)
               for p in (ROOT / PACKAGE).rglob("__init__.py")}
    assert on_disk - listed == set(), "add these to [tool.setuptools] packages"
    mapped = PYPROJECT["tool"]["setuptools"]["package-dir"]
    assert listed - on_disk == set(mapped)
    for package, folder in mapped.items():
        assert (ROOT / folder).is_dir(), (package, folder)


def test_resources_find_the_repository_folders():
    from drake_objattn import resources

    assert resources.pr2_facts_path() == ROOT / "models" / "pr2" / "pr2_facts.yaml"
    assert resources.region_proposer_path() == (ROOT / "models" / "perception"
                                               / "region_proposer.pt")
    assert resources.scenario_path("pour") == ROOT / "diagrams" / "pour.yaml"
    assert resources.scenario_path("sweep.yaml") == ROOT / "diagrams" / "sweep.yaml"
    assert "eval_mugs" in resources.scenario_names()
    with pytest.raises(resources.DataFileNotFoundError, match="no shipped scenario 'nope'"):
        resources.scenario_path("nope")
    with pytest.raises(ValueError, match="bare name"):
        resources.scenario_path("diagrams/pour.yaml")


def test_resources_prefer_the_installed_layout(tmp_path, monkeypatch):
    from drake_objattn import resources

    (tmp_path / "pr2").mkdir()
    (tmp_path / "pr2" / "pr2_facts.yaml").write_text("{}")
    monkeypatch.setattr(resources, "_INSTALLED", tmp_path)
    assert resources.pr2_facts_path() == tmp_path / "pr2" / "pr2_facts.yaml"
    # A folder missing from the installed layout still falls back to the source.
    assert resources.scenario_path("pour") == ROOT / "diagrams" / "pour.yaml"
    monkeypatch.setattr(resources, "_PACKAGE", tmp_path / "nowhere" / PACKAGE)
    with pytest.raises(resources.DataFileNotFoundError, match="reinstall"):
        resources.region_proposer_path()


def test_wheel_ships_the_data_that_resources_name(tmp_path):
    """Build the wheel (no dependencies, no isolation: ~10 s) and check that
    each file resources.py hands out is inside it under drake_objattn/_data."""
    from drake_objattn import resources

    pytest.importorskip("setuptools")
    src = tmp_path / "src"  # a copy, so the build leaves nothing in the checkout
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    for name in (PACKAGE, "models", "diagrams"):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    out = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "--quiet", "-w", str(out), str(src)], check=True, cwd=tmp_path, timeout=300)
    (wheel,) = out.glob("drake_objattn-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    wanted = {
        resources.pr2_facts_path(): "pr2",
        resources.region_proposer_path(): "perception",
        **{resources.scenario_path(n): "diagrams" for n in resources.scenario_names()},
    }
    for path, folder in wanted.items():
        assert f"{PACKAGE}/_data/{folder}/{path.name}" in names, path
    assert f"{PACKAGE}/resources.py" in names
    assert not any(n.startswith(("tests/", "models/", "diagrams/")) for n in names)
