"""Layering: the import graph of drake_objattn has no cycles and no import
from a lower layer to a higher one.

The graph is built from the AST of every module, imports inside functions
included (a lazy import is still a dependency). `from pkg import name` counts
as an import of the module `pkg.name` when that is a module, else of `pkg`.
An import of a package's ``__init__`` is not an edge (the ``__init__`` files
are docstrings only: checked below).

The layers, lowest first; a module may import from its own layer and from the
layers below it, never from a layer above:

    0 base        atomic_io, cache_paths, errors, resources, timing, torch_io,
                  executor, executor_spawn, executor_ray, forkserver_warmup,
                  job_failure, plots, replay_view, provenance: plumbing that
                  knows no robot
    1 world       world/*, scenario, scenario_schema, scenario_validation (the scene
                  description the world builds)
    2 perception  perception/*: backbone, proposals, boxes, f(o), occlusion
    3 learning    attention/* (task attention), gps/* (MDGPS, LQR, pi_theta)
    4 systems     systems/*: the LeafSystems wrapping layers 2-3
    5 diagram     diagram, simulate, robot_info, closed_loop: building and
                  running the Drake diagram
    6 tasks       tasks/* (pour, sweep, demos, training, evaluation),
                  pretraining/* (rendering data sets through the diagram and
                  training the perception nets on them), overlays, paper_table
                  (with paper_rows, row_cache, paper_render),
                  envs (the Gymnasium environments over the tasks' diagrams)
    7 cli         cli, commands/* (the subcommands, one module per group)

The KNOWN lists below name the cycles and upward imports still tolerated
(none today); the test fails on any import not listed there, and also when a
listed one has gone (so the list shrinks).
"""

from __future__ import annotations

import ast
from pathlib import Path

from conftest import ROOT

PACKAGE = "drake_objattn"

LAYERS = {
    "base": 0, "world": 1, "perception": 2, "learning": 3, "systems": 4,
    "diagram": 5, "tasks": 6, "cli": 7,
}

#: Where each top-level module or subpackage of drake_objattn sits.
PLACE = {
    "atomic_io": "base", "cache_paths": "base", "errors": "base", "resources": "base",
    "timing": "base", "torch_io": "base", "executor": "base", "executor_spawn": "base",
    "executor_ray": "base", "forkserver_warmup": "base", "job_failure": "base",
    "plots": "base",
    "replay_view": "base", "provenance": "base", "host_speed": "base",
    "world": "world", "scenario": "world", "scenario_schema": "world",
    "scenario_validation": "world",
    "perception": "perception",
    "attention": "learning", "gps": "learning",
    "systems": "systems",
    "diagram": "diagram", "simulate": "diagram", "robot_info": "diagram",
    "closed_loop": "diagram",
    "tasks": "tasks", "pretraining": "tasks", "overlays": "tasks", "paper_table": "tasks",
    "envs": "tasks", "paper_rows": "tasks", "row_cache": "tasks", "paper_render": "tasks",
    "cli": "cli", "commands": "cli",
}

#: Cycles tolerated, each as the sorted tuple of its modules (without the
#: package prefix): none.
KNOWN_CYCLES: set = set()

#: Upward imports tolerated, (importer, imported): none.
KNOWN_UPWARD: set = set()

#: The one import an ``__init__`` may make: the package's own registers the
#: Gymnasium environments (envs/__init__.py imports nothing of the package,
#: and its entry points are strings, so nothing heavy is imported).
INIT_IMPORTS = {("drake_objattn/__init__.py", "drake_objattn.envs")}


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def import_graph(root: Path, package: str) -> dict[str, dict[str, int]]:
    """{importer: {imported: first line}} over the modules of `package`
    (names relative to it), from every import statement in the file."""
    files = {module_name(p, root): p for p in sorted((root / package).rglob("*.py"))}

    def resolve(name: str) -> str | None:
        while name and name not in files:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, dict[str, int]] = {}
    for module, path in files.items():
        is_package = path.name == "__init__.py"
        edges = graph.setdefault(module, {})
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = module.split(".")[: len(module.split(".")) - node.level
                                              + (1 if is_package else 0)]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module or ""
                targets = [f"{source}.{a.name}" if f"{source}.{a.name}" in files else source
                           for a in node.names]
            else:
                continue
            for target in targets:
                if target.split(".")[0] != package:
                    continue
                found = resolve(target)
                if found is None or found == module or files[found].name == "__init__.py":
                    continue
                edges.setdefault(found, node.lineno)
    prefix = package + "."
    return {m.removeprefix(prefix): {d.removeprefix(prefix): line for d, line in e.items()}
            for m, e in graph.items() if m != package}


def layer_of(module: str) -> int:
    top = module.split(".")[0]
    assert top in PLACE, f"{module}: place {top!r} in a layer (PLACE in tests/test_layers.py)"
    return LAYERS[PLACE[top]]


def cycles(graph: dict[str, dict[str, int]]) -> list[tuple[str, ...]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, {}):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(tuple(sorted(component)))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def upward_imports(graph: dict[str, dict[str, int]]) -> dict[tuple[str, str], int]:
    return {(m, d): line for m, edges in graph.items() for d, line in edges.items()
            if layer_of(d) > layer_of(m)}


GRAPH = import_graph(ROOT, PACKAGE)


def _where(module: str) -> str:
    path = Path(PACKAGE, *module.split("."))
    return str(path / "__init__.py") if (ROOT / path).is_dir() else f"{path}.py"


def test_every_module_has_a_layer():
    for module in GRAPH:
        layer_of(module)


def test_no_upward_import():
    found = upward_imports(GRAPH)
    new = [f"{_where(m)}:{line}: imports {d} ({PLACE[d.split('.')[0]]}, above "
           f"{PLACE[m.split('.')[0]]})" for (m, d), line in sorted(found.items())
           if (m, d) not in KNOWN_UPWARD]
    assert not new, "upward imports:\n" + "\n".join(new)
    gone = KNOWN_UPWARD - set(found)
    assert not gone, f"no longer upward, remove from KNOWN_UPWARD: {sorted(gone)}"


def test_no_import_cycle():
    found = cycles(GRAPH)
    new = []
    for cycle in found:
        if cycle in KNOWN_CYCLES:
            continue
        inside = [f"{_where(m)}:{GRAPH[m][d]}: imports {d}"
                  for m in cycle for d in GRAPH[m] if d in cycle]
        new.append(" <-> ".join(cycle) + "\n  " + "\n  ".join(inside))
    assert not new, "import cycles:\n" + "\n".join(new)
    gone = KNOWN_CYCLES - set(found)
    assert not gone, f"no longer cycles, remove from KNOWN_CYCLES: {sorted(gone)}"


def test_package_inits_import_nothing_of_the_package():
    """An ``__init__`` importing its submodules would hide edges above."""
    for init in (ROOT / PACKAGE).rglob("__init__.py"):
        for node in ast.walk(ast.parse(init.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level:
                raise AssertionError(f"{init.relative_to(ROOT)}:{node.lineno}: relative import")
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                         else [node.module or ""])
                where = str(init.relative_to(ROOT))
                assert not any(n.split(".")[0] == PACKAGE and (where, n) not in INIT_IMPORTS
                               for n in names), f"{where}:{node.lineno}: imports the package"


# -- the checker itself ------------------------------------------------------

def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = tmp_path / "pkg" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return tmp_path


def test_checker_sees_function_level_and_relative_imports(tmp_path):
    root = _package(tmp_path, {
        "__init__.py": "",
        "a.py": "def f():\n    from pkg.b import thing\n",
        "b.py": "from . import c\n",
        "c.py": "import pkg.a\n",
        "sub/__init__.py": "",
        "sub/d.py": "from ..c import x\nfrom pkg.sub import e\n",
        "sub/e.py": "",
    })
    graph = import_graph(root, "pkg")
    assert graph["a"] == {"b": 2}
    assert graph["b"] == {"c": 1}
    assert graph["c"] == {"a": 1}
    assert graph["sub.d"] == {"c": 1, "sub.e": 2}
    assert cycles(graph) == [("a", "b", "c")]


def test_checker_names_an_upward_import():
    graph = {"world.x": {"perception.boxes": 7}, "perception.boxes": {"world.y": 3},
             "world.y": {}}
    assert upward_imports(graph) == {("world.x", "perception.boxes"): 7}
