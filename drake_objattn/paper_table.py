"""`objattn paper-table`: the paper's experiment table from one command.

Each row is a declared command (an `objattn` subcommand or a benchmark
script, run as a subprocess from the project root, its JSON read from
stdout) and a parser that turns that JSON into cells (k/n with the Wilson
95 % interval, beside the paper's number and the goal). A row needs files
(policies, attention files); a missing one is made first by its declared
commands (`MAKE`), so the table trains whatever is missing.

A row whose command this checkout does not have (the command, or one that
makes its inputs, exits 2: an unknown subcommand or option, an unsupported
--task) is reported "not available" with that error line, never faked; when
the code arrives the same command fills it in. A row that runs and fails
(another exit code) is shown "failed" with its last error line and the
table goes on; neither is cached.

Resume: each measured row's result is cached in `docs/results/rows/<row>.json`
with its command, the commit that produced it, its wall time, the SHA-256 of
every input file it reads (`row_inputs`: the policy, the attention file the
policy names, the scenario YAML and every mesh or texture folder it names)
and the code version (`code_version`). A cached row is reused only while its
command, every input hash and the code version are unchanged (`--force`
reruns, `--rows` picks rows). A row fails loudly (status "failed", not
cached) when any rollout job failed or a cell holds fewer rollouts than the
row asked for.

The pour and sweep rows run on the TEST split (`objattn evaluate --split
test`, tasks/pour/conditions.TEST_STREAM): placements drawn from a seed
stream that no other command uses by default, so nothing in the design was
chosen on them; 32 per cell. `docs/results/paper_table.md` and `.json` are written from the
cache after every row, and `docs/results/paper_figure.png` (one panel per scene:
bars per mug and method with Wilson whiskers; plots.plot_paper_figure).

Summaries never add k/n over cells (the cells of one scene share their
placements, so their rollouts are not independent): each scene and method
is summarised by its worst cell and the number of cells that meet the goal
(`summaries`).
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

#: The mug presets of the pouring figure, training mug first.
MUGS = ("brown", "pink", "white", "blue", "black_and_white", "tall_green", "short_red")
#: Placements per cell, on the test split (SPLIT).
POSITIONS = 32
SPLIT = "test"
ROWS_DIR = Path("docs/results/rows")
OUT_DIR = Path("docs/results")


@dataclasses.dataclass(frozen=True)
class Row:
    """One experiment: `command` (argv after the interpreter: ["-m",
    "drake_objattn.cli", ...] or ["benchmarks/x.py", ...]) prints JSON that
    `parse` turns into cells; `needs`: files that must exist first (see MAKE);
    `inputs`: files it reads that its command does not name (row_inputs finds
    the rest)."""

    key: str
    what: str
    command: tuple
    parse: Callable[[dict], list]
    needs: tuple = ()
    group: str = ""
    inputs: tuple = ()


def objattn(*args) -> tuple:
    return ("-m", "drake_objattn.cli", *args)


#: How each needed file is made when it is missing: commands in order.
MAKE = {
    "attention/pour_brown.pt": [
        objattn("collect-demos", "--scenario_file", "diagrams/pour.yaml", "--num", "10",
                "--out", "demos/pour_brown.hdf5", "--workers", "2", "--quiet", "--json"),
        objattn("collect-demos", "--scenario_file", "diagrams/pour_clutter_demos.yaml", "--num",
                "10", "--out", "demos/pour_clutter_demos.hdf5", "--workers", "2", "--quiet",
                "--json"),
        objattn("train-attention", "--scenario_file", "diagrams/pour.yaml", "--init_object",
                "mug", "--demos", "demos/pour_brown.hdf5", "demos/pour_clutter_demos.hdf5",
                "--vectors", "1", "--names", "mug", "--out", "attention/pour_brown.pt",
                "--quiet", "--json")],
    "attention/pour_brown_distractor.pt": [
        objattn("collect-demos", "--scenario_file", "diagrams/pour_distractor.yaml", "--num", "6",
                "--out", "demos/pour_distractor.hdf5", "--workers", "2", "--quiet", "--json"),
        objattn("train-attention", "--init", "attention/pour_brown.pt", "--demos",
                "demos/pour_distractor.hdf5", "--out", "attention/pour_brown_distractor.pt",
                "--quiet", "--json")],
    "attention/sweep_citrus_dustpan.pt": [
        objattn("collect-demos", "--scenario_file", "diagrams/sweep_demos.yaml", "--num", "10",
                "--out", "demos/sweep_ctx.hdf5", "--workers", "2", "--quiet", "--json"),
        objattn("collect-demos", "--scenario_file", "diagrams/sweep_citrus_distractors.yaml",
                "--num", "8", "--out", "demos/sweep_citrus_distractors_ctx.hdf5", "--workers", "2",
                "--quiet", "--json"),
        objattn("train-attention", "--scenario_file", "diagrams/sweep_demos.yaml", "--init_object",
                "orange", "--init_object", "dustpan", "--demos", "demos/sweep_ctx.hdf5",
                "--vectors", "2", "--names", "orange,dustpan", "--objectness_prior", "0",
                "--depth_occlusion", "0",
                "--out", "attention/sweep_orange_dustpan_ctx.pt", "--quiet", "--json"),
        objattn("train-attention", "--init", "attention/sweep_orange_dustpan_ctx.pt", "--demos",
                "demos/sweep_ctx.hdf5", "demos/sweep_citrus_distractors_ctx.hdf5", "--vectors",
                "2", "--names",
                "citrus,dustpan", "--out", "attention/sweep_citrus_dustpan.pt", "--quiet",
                "--json")],
    "policies/pour.pt": [
        objattn("train-policy", "--task", "pour", "--attention", "attention/pour_brown.pt",
                "--conditions", "16", "--out", "policies/pour.pt", "--workers", "2", "--quiet",
                "--json")],
    "policies/pour_novision.pt": [
        objattn("train-policy", "--task", "pour", "--no_vision", "--conditions", "16", "--out",
                "policies/pour_novision.pt", "--workers", "2", "--quiet", "--json")],
    "models/perception/rawpixels_brown.pt": [
        objattn("pretrain-rawpixels", "--out", "models/perception/rawpixels_brown.pt",
                "--epochs", "2", "--threads", "2", "--quiet", "--json")],
    "policies/pour_rawpixels.pt": [
        objattn("train-policy", "--task", "pour", "--rawpixels",
                "models/perception/rawpixels_brown.pt", "--conditions", "16", "--out",
                "policies/pour_rawpixels.pt", "--workers", "2", "--quiet", "--json")],
    "policies/sweep.pt": [
        objattn("train-policy", "--task", "sweep", "--attention",
                "attention/sweep_orange_dustpan.pt", "--out", "policies/sweep.pt", "--workers",
                "2", "--quiet", "--json")],
    "models/perception/rawpixels_clutter.pt": [
        objattn("pretrain-rawpixels", "--scenario_file", "diagrams/pour_clutter_demos.yaml",
                "--redraw_clutter_every", "50", "--out", "models/perception/rawpixels_clutter.pt",
                "--epochs", "2", "--threads", "2", "--quiet", "--json")],
    "policies/pour_rawpixels_clutter.pt": [
        objattn("train-policy", "--task", "pour", "--rawpixels",
                "models/perception/rawpixels_clutter.pt", "--scenario_file",
                "diagrams/pour_clutter_demos.yaml", "--conditions", "16", "--out",
                "policies/pour_rawpixels_clutter.pt", "--workers", "2", "--quiet", "--json")],
    "policies/sweep_novision.pt": [
        objattn("train-policy", "--task", "sweep", "--no_vision", "--out",
                "policies/sweep_novision.pt", "--workers", "2", "--quiet", "--json")],
}
#: Files a made file needs first.
MAKE_NEEDS = {
    "attention/pour_brown_distractor.pt": ("attention/pour_brown.pt",),
    "policies/pour.pt": ("attention/pour_brown.pt",),
    "policies/pour_rawpixels.pt": ("models/perception/rawpixels_brown.pt",),
    "policies/pour_rawpixels_clutter.pt": ("models/perception/rawpixels_clutter.pt",),
}


# ---------------------------------------------------------------- parsers


def _cell(label, paper, goal, k, n, ci95, **extra) -> dict:
    return {"label": label, "paper": paper, "goal": goal, "k": int(k), "n": int(n),
            "rate": round(k / n, 4) if n else None, "ci95": ci95, **extra}


def _almonds(cell: dict) -> dict:
    keep = ("in_mug_mean", "spilled_mean", "in_bottle_mean", "in_distractor_mean", "diverged")
    return {k: cell[k] for k in keep if k in cell}


def per_mug(prefix: str, paper: dict, goal: dict, series: str) -> Callable[[dict], list]:
    """Cells of an `objattn evaluate` JSON, one per mug (`series`: the
    pouring figure's bar group: ours, raw pixels, no vision)."""
    def parse(result: dict) -> list:
        return [_cell(f"{prefix}{mug}", paper.get(mug, paper.get("*", "")),
                      goal.get(mug, goal.get("*", "")), c["k"], c["n"], c["ci95"],
                      mug=mug, series=series, **_almonds(c))
                for mug, c in result["cells"].items()]
    return parse


def mesh_mugs(result: dict) -> list:
    """Cells of benchmarks/mesh_vs_preset_mug.py --mesh_only."""
    out = []
    for mug, entry in result["policy"].items():
        if "error" in entry:  # its evaluation stopped: shown, not counted
            out.append({"label": f"pour, ours, mesh mug: {mug}", "paper": "high",
                        "goal": ">= 0.9", "k": None, "n": None, "rate": None, "ci95": None,
                        "failed": entry["error"], "mug": mug})
            continue
        c = entry["mesh"]
        out.append(_cell(f"pour, ours, mesh mug: {mug}", "high", ">= 0.9", c["k"], c["n"],
                         c["ci95"],
                         mug=mug, **_almonds(c)))
    return out


def distractor(label: str, paper: str, goal: str, *, series: str = "",
               scene: str = "") -> Callable[[dict], list]:
    """The distractor rows: k/n = the pour succeeded into the target (more
    almonds in it than anywhere else outside the bottle, the distractor's
    counted as spilled, so it implies the target beat the distractor);
    `correct_mug` beside it: k/n with the target getting more than the
    distractor, whatever was spilled."""
    def parse(result: dict) -> list:
        (c,) = result["cells"].values()
        cm = c["correct_mug"]
        tags = {"series": series, "scene": scene} if series else {}
        return [_cell(label, paper, goal, c["k"], c["n"], c["ci95"],
                      correct_mug=f"{cm['k']}/{cm['n']}", correct_mug_ci95=cm["ci95"],
                      received=c["received"], **tags, **_almonds(c))]
    return parse


def four_mugs(label: str, *, series: str = "") -> Callable[[dict], list]:
    """Which mug received the most almonds: one cell per mug, k = rollouts in
    which it got strictly the most (ties and no almonds: 'none')."""
    def parse(result: dict) -> list:
        from drake_objattn.tasks.evaluate_policy import wilson_interval

        (c,) = result["cells"].values()
        rows = result["rollouts"]
        n = len(rows)
        names = ["mug", *c["in_others_mean"]]
        means = {"mug": c["in_mug_mean"], **c["in_others_mean"]}
        out = []
        for name in [*names, "none"]:
            k = int(c["received"].get(name, 0))
            shown = "brown_mug" if name == "mug" else name
            extra = {"almonds_mean": means[name]} if name in means else {}
            if name == "mug" and series:  # the pour into the target: the figure's bar
                extra.update(series=series, scene="four mugs: into brown")
            out.append(_cell(f"{label}: received by {shown}",
                             "pink chosen" if name == "pink_mug" else "",
                             "measured", k, n, wilson_interval(k, n), **extra))
        return out
    return parse


def attention_cells(variants: dict) -> Callable[[dict], list]:
    """eval-attention cells (`variants`: JSON cell key -> (label, paper, goal))."""
    def parse(result: dict) -> list:
        out = []
        for key, (label, paper, goal) in variants.items():
            c = result["cells"][key]
            out.append(_cell(label, paper, goal, c["k"], c["n"], c["ci95"]))
        return out
    return parse


def sweep_cells(label: str, paper: str, goal: str, series: str = "") -> Callable[[dict], list]:
    """The sweep's evaluate JSON: every cell it reports."""
    def parse(result: dict) -> list:
        return [_cell(f"{label}" + ("" if len(result["cells"]) == 1 else f" ({name})"),
                      paper, goal, c["k"], c["n"], c["ci95"],
                      **({"series": series} if series else {}),
                      **({"attention_frames": c["attention_frames"]}
                         if c.get("attention_frames") else {}))
                for name, c in result["cells"].items()]
    return parse


def _sweep_evaluate(policy: str) -> tuple:
    """evaluate of a sweep policy at the table's layouts (the test split)."""
    return objattn("evaluate", "--policy", policy, "--scenario_file", "diagrams/sweep.yaml",
                   "--split", SPLIT, "--positions", str(POSITIONS), "--workers", "2",
                   "--replay_dir", "none", "--quiet", "--json")


def _evaluate(*args, replay_dir: str = "none") -> tuple:
    return objattn("evaluate", *args, "--split", SPLIT, "--positions", str(POSITIONS),
                   "--workers", "2", "--replay_dir", replay_dir, "--quiet", "--json")


#: The pour's methods: (row key suffix, label, policy file, figure series).
METHODS = (
    ("ours", "ours", "policies/pour.pt", "ours"),
    ("rawpixels", "raw pixels", "policies/pour_rawpixels.pt", "raw pixels"),
    ("rawpixels_clutter", "raw pixels, clutter-trained", "policies/pour_rawpixels_clutter.pt",
     "raw pixels, clutter-trained"),
    ("novision", "no vision", "policies/pour_novision.pt", "no vision"),
)
#: The pour's scenes where every method is measured per mug: (key prefix,
#: label, scenario arguments). Clutter is drawn afresh at every placement.
SCENES = (
    ("pour", "plain table", ()),
    ("clutter", "own clutter", ("--scenario_file", "diagrams/pour_clutter.yaml",
                                "--redraw_layout")),
    ("foreign", "foreign clutter", ("--scenario_file", "diagrams/pour_foreign_clutter.yaml",
                                    "--redraw_layout")),
)
#: The paper's figures per method (the plain table's; in clutter the paper
#: reports ours only).
PAPER = {"ours": {"brown": "high (training mug)", "*": "high"},
         "rawpixels": {"brown": "works (training mug)", "*": "~0"},
         "rawpixels_clutter": {"*": ""}, "novision": {"*": "low"}}
GOAL = {"ours": {"brown": ">= 0.95", "*": ">= 0.9"}, "rawpixels": {"*": "measured"},
        "rawpixels_clutter": {"*": "measured"}, "novision": {"*": "measured"}}


def _per_mug_rows() -> tuple:
    rows = []
    for scene, scene_label, scene_args in SCENES:
        for method, label, policy, series in METHODS:
            replays = "results/paper/replays" if (scene, method) == ("pour", "ours") else "none"
            rows.append(Row(
                f"{scene}_{method}", f"pour, {label}, {scene_label}",
                _evaluate("--policy", policy, *scene_args, "--mugs", ",".join(MUGS),
                          replay_dir=replays),
                per_mug(f"{scene_label}, {label}: ", PAPER[method], GOAL[method], series),
                needs=(policy,), group=scene_label))
    return tuple(rows)


def _distractor_rows(scene: str, label: str, scenario: str) -> tuple:
    """Ours with the shipped and the finetuned attention, and the baselines,
    with one distractor mug."""
    args = ("--scenario_file", scenario, "--redraw_layout")
    rows = [Row(f"distractor_{scene}_before", f"distractor {label}, shipped attention",
                _evaluate("--policy", "policies/pour.pt", "--attention", "attention/pour_brown.pt",
                          *args),
                distractor(f"distractor {label}, ours, not finetuned",
                           "50%" if scene == "pink" else "(50%, pink)", "measured",
                           series="ours" if scene == "pink" else "",
                           scene=f"distractor {label}"),
                needs=("policies/pour.pt", "attention/pour_brown.pt"), group="distractor"),
            Row(f"distractor_{scene}_finetuned", f"distractor {label}, finetuned attention",
                _evaluate("--policy", "policies/pour.pt", "--attention",
                          "attention/pour_brown_distractor.pt", *args),
                distractor(f"distractor {label}, ours, finetuned", "100%", ">= 0.95"),
                needs=("policies/pour.pt", "attention/pour_brown_distractor.pt"),
                group="distractor")]
    if scene == "pink":
        for method, mlabel, policy, series in METHODS[1:]:
            rows.append(Row(f"distractor_{scene}_{method}", f"distractor {label}, {mlabel}",
                            _evaluate("--policy", policy, *args),
                            distractor(f"distractor {label}, {mlabel}", "", "measured",
                                       series=series, scene=f"distractor {label}"),
                            needs=(policy,), group="distractor"))
    return tuple(rows)


def _four_mug_rows() -> tuple:
    args = ("--scenario_file", "diagrams/pour_four_mugs.yaml", "--redraw_layout")
    rows = [Row("four_mugs", "all four mugs at once, shipped attention",
                _evaluate("--policy", "policies/pour.pt", "--attention", "attention/pour_brown.pt",
                          *args),
                four_mugs("four mugs, ours, not finetuned", series="ours"),
                needs=("policies/pour.pt", "attention/pour_brown.pt"), group="four mugs"),
            Row("four_mugs_finetuned", "all four mugs at once, finetuned attention",
                _evaluate("--policy", "policies/pour.pt", "--attention",
                          "attention/pour_brown_distractor.pt", *args),
                four_mugs("four mugs, ours, finetuned"),
                needs=("policies/pour.pt", "attention/pour_brown_distractor.pt"),
                group="four mugs")]
    for method, label, policy, series in METHODS[1:]:
        rows.append(Row(f"four_mugs_{method}", f"all four mugs at once, {label}",
                        _evaluate("--policy", policy, *args),
                        four_mugs(f"four mugs, {label}", series=series),
                        needs=(policy,), group="four mugs"))
    return tuple(rows)


ROWS = (
    *_per_mug_rows(),
    Row("pour_mesh_mugs", "pour, ours, our mugs loaded as container meshes",
        ("benchmarks/mesh_vs_preset_mug.py", "--policy", "policies/pour.pt", "--split", SPLIT,
         "--positions", str(POSITIONS), "--mugs", ",".join(MUGS), "--mesh_only", "--workers",
         "2"),
        mesh_mugs, needs=("policies/pour.pt",), inputs=("diagrams/pour.yaml",),
        group="plain table"),
    *_distractor_rows("pink", "pink", "diagrams/pour_distractor.yaml"),
    *_distractor_rows("bw", "black-and-white", "diagrams/pour_distractor_bw.yaml"),
    *_four_mug_rows(),
    Row("sweep_ours", "sweep, ours",
        _sweep_evaluate("policies/sweep.pt"),
        sweep_cells("sweep, ours", "77%", ">= 0.85", "ours"), needs=("policies/sweep.pt",),
        group="sweep"),
    Row("sweep_novision", "sweep, no vision",
        _sweep_evaluate("policies/sweep_novision.pt"),
        sweep_cells("sweep, no vision", "11%", "measured", "no vision"),
        needs=("policies/sweep_novision.pt",),
        group="sweep"),
    Row("citrus", "citrus attention (argmax on the fruit), after broadening",
        objattn("eval-attention", "--attention", "attention/sweep_citrus_dustpan.pt",
                "--scenario_file", "diagrams/eval_citrus.yaml", "--targets", "fruit,dustpan",
                "--episodes", "60", "--workers", "2", "--quiet", "--json"),
        attention_cells({"fruit:lemon": ("citrus attention: lemon", "qualitative", ">= 0.9"),
                         "fruit:lime": ("citrus attention: lime", "qualitative", ">= 0.9"),
                         "fruit:orange": ("citrus attention: orange", "qualitative", "")}),
        needs=("attention/sweep_citrus_dustpan.pt",), group="citrus"),
)


# ---------------------------------------------------------------- running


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
            for name, cell in part["cells"].items():
                if isinstance(cell, dict) and cell.get("n") != part["positions"]:
                    return (f"cell {name!r} holds {cell.get('n')} rollouts, the row asked for "
                            f"{part['positions']}")
    if isinstance(result.get("positions"), int):
        for name, entry in (result.get("policy") or {}).items():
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


@dataclasses.dataclass
class Outcome:
    returncode: int
    stdout: str
    stderr: str
    wall_s: float


def run_command(argv: tuple, root: Path, log: Callable[[str], None]) -> Outcome:
    """Runs `python argv...` in `root`; stderr (progress, logs) goes to the
    log and is kept (its last line names an error)."""
    log("$ python " + " ".join(argv))
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, *argv], cwd=root, capture_output=True, text=True)
    return Outcome(proc.returncode, proc.stdout, proc.stderr, time.perf_counter() - start)


class NotAvailable(Exception):
    """A row's command, or one that makes its inputs, is not in this checkout."""


def _last_line(text: str) -> str:
    lines = [line for line in text.strip().splitlines() if line.strip()]
    return lines[-1].strip() if lines else ""


def _check(outcome: Outcome, argv: tuple) -> None:
    if outcome.returncode == 2:
        raise NotAvailable(_last_line(outcome.stderr) or f"exit 2: python {' '.join(argv)}")
    if outcome.returncode != 0:
        raise RuntimeError(f"python {' '.join(argv)} failed (exit {outcome.returncode}): "
                           f"{_last_line(outcome.stderr)}")


def make_file(path: str, root: Path, run, log, made: list, seen=()) -> None:
    """Makes `path` (and what it needs) with MAKE's commands when it is missing."""
    if (root / path).is_file():
        return
    if path in seen or path not in MAKE:
        raise NotAvailable(f"{path} is missing and the table knows no command that makes it")
    for need in MAKE_NEEDS.get(path, ()):
        make_file(need, root, run, log, made, (*seen, path))
    for argv in MAKE[path]:
        outcome = run(argv, root, log)
        _check(outcome, argv)
        made.append({"file": path, "command": " ".join(argv), "wall_s": round(outcome.wall_s, 1)})
    if not (root / path).is_file():
        raise RuntimeError(f"the commands that make {path} ran but did not write it")


def cached(root: Path, row: Row, inputs: dict | None = None) -> dict | None:
    """The row's cache entry while its command, input hashes (`inputs`, else
    row_inputs) and code version are those of today; else None."""
    path = root / ROWS_DIR / f"{row.key}.json"
    if not path.is_file():
        return None
    try:
        entry = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    if entry.get("command") != list(row.command):
        return None
    if entry.get("code_version") != code_version():
        return None
    return entry if entry.get("inputs") == (inputs or row_inputs(row, root)) else None


def run_row(row: Row, root: Path, *, run=run_command, log=print) -> dict:
    """Runs one row (making its inputs first) -> its cache entry; a row that
    cannot run here -> {"status": "not available", "reason": ...}."""
    made: list = []
    start = time.perf_counter()
    try:
        for need in row.needs:
            make_file(need, root, run, log, made)
        outcome = run(row.command, root, log)
        _check(outcome, row.command)
    except NotAvailable as e:
        return {"row": row.key, "status": "not available", "reason": str(e),
                "command": list(row.command)}
    except RuntimeError as e:  # it ran and failed: shown in the table, not cached
        return {"row": row.key, "status": "failed", "reason": " ".join(str(e).split())[:500],
                "command": list(row.command)}
    result = json.loads(outcome.stdout.strip().splitlines()[-1])
    short = incomplete(result)
    if short is not None:  # fewer rollouts than asked: shown, not cached
        return {"row": row.key, "status": "failed", "reason": short,
                "command": list(row.command)}
    return {"row": row.key, "status": "measured", "what": row.what,
            "command": list(row.command), "commit": git_commit(root),
            "inputs": row_inputs(row, root), "code_version": code_version(),
            "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "wall_s": round(time.perf_counter() - start, 1), "made": made,
            "cells": row.parse(result), "seeds": _seeds(result), "result": result}


def _seeds(result: dict) -> dict:
    keys = ("position_seed", "layout_seed", "redraw_layout", "episodes", "seed")
    return {k: result[k] for k in keys if k in result}


def paper_table(root: Path = Path("."), *, rows=None, force: bool = False, run=run_command,
                log=print, progress: bool = True) -> dict:
    """Runs the table's rows (cached ones skipped unless `force`), then
    writes docs/results/paper_table.{md,json} and paper_figure.png."""
    from tqdm import tqdm

    from drake_objattn.atomic_io import atomic_write

    root = Path(root)
    known = {row.key: row for row in ROWS}
    chosen = list(known) if not rows else list(rows)
    unknown = [k for k in chosen if k not in known]
    if unknown:
        raise ValueError(f"--rows {','.join(unknown)}: unknown row(s); choose from "
                         f"{', '.join(known)}")
    start = time.perf_counter()
    entries: dict = {}
    for key in tqdm(chosen, desc="paper table", unit="row", disable=not progress):
        row = known[key]
        entry = None if force else cached(root, row)
        if entry is None:
            entry = run_row(row, root, run=run, log=log)
            if entry["status"] == "measured":
                atomic_write(root / ROWS_DIR / f"{key}.json", json.dumps(entry, indent=1))
        entries[key] = entry
        write_outputs(root, _all_entries(root, entries))
    table = write_outputs(root, _all_entries(root, entries))
    table["this_run_wall_s"] = round(time.perf_counter() - start, 1)
    return table


def _all_entries(root: Path, fresh: dict) -> dict:
    """Every row of ROWS: this run's entry, else its cached one, else not run."""
    out = {}
    for row in ROWS:
        entry = fresh.get(row.key) or cached(root, row)
        out[row.key] = entry or {"row": row.key, "status": "not run",
                                 "reason": "not run yet (objattn paper-table --rows "
                                           f"{row.key})", "command": list(row.command)}
    return out


def write_outputs(root: Path, entries: dict) -> dict:
    """paper_table.json, paper_table.md and paper_figure.png from the entries."""
    from drake_objattn.atomic_io import atomic_write

    rows = []
    for row in ROWS:
        e = entries[row.key]
        if "result" in e:  # cells from the cached JSON, by today's parser
            e = {**e, "cells": row.parse(e["result"])}
        rows.append({"row": row.key, "what": row.what, "group": row.group,
                     "status": e["status"], "reason": e.get("reason"),
                     "command": "python " + " ".join(row.command),
                     "commit": e.get("commit"), "wall_s": e.get("wall_s"),
                     "seeds": e.get("seeds"), "cells": e.get("cells", [])})
    measured = [r for r in rows if r["status"] == "measured"]
    table = {"benchmark": "paper_table", "split": SPLIT, "rows": rows,
             "rows_measured": len(measured), "rows_total": len(rows),
             "wall_s_sum_of_rows": round(sum(r["wall_s"] or 0 for r in measured), 1)}
    table["summaries"] = summaries(table)
    out = root / OUT_DIR
    atomic_write(out / "paper_table.json", json.dumps(table, indent=1))
    atomic_write(out / "paper_table.md", render_markdown(table))
    from drake_objattn.plots import plot_paper_figure

    table["figure"] = str(plot_paper_figure(table, out / "paper_figure.png"))
    return table


def _meets(goal: str, rate: float) -> bool | None:
    """Does `rate` meet a goal written ">= x"? None for other goals."""
    goal = (goal or "").strip()
    if not goal.startswith(">="):
        return None
    try:
        return rate >= float(goal[2:])
    except ValueError:
        return None


def summaries(table: dict) -> list[dict]:
    """Per (row group, method series): the worst cell and how many cells
    meet their goal (no k/n summed over cells)."""
    groups: dict = {}
    for row in table["rows"]:
        if row["status"] != "measured":
            continue
        for c in row["cells"]:
            if c.get("series") and c.get("mug") and c.get("k") is not None and c.get("n"):
                groups.setdefault((row["group"], c["series"]), []).append(c)
    out = []
    for (scene, series), cells in groups.items():
        worst = min(cells, key=lambda c: (c["k"] / c["n"], c["ci95"][1]))
        met = [_meets(c["goal"], c["k"] / c["n"]) for c in cells]
        out.append({"scene": scene, "series": series, "cells": len(cells),
                    "worst_label": worst["label"], "worst_k": worst["k"], "worst_n": worst["n"],
                    "worst_rate": worst["k"] / worst["n"], "worst_ci95": worst["ci95"],
                    "at_goal": None if all(m is None for m in met)
                    else f"{sum(bool(m) for m in met)}/{len(cells)}"})
    return out


def _fmt_cell(c: dict) -> str:
    if c.get("failed"):
        return f"**failed**: {c['failed']}"
    lo, hi = c["ci95"]
    return f"{c['k']}/{c['n']} = {c['rate']:.2f} [{lo:.2f}, {hi:.2f}]"


def _extras(c: dict) -> str:
    parts = []
    if "in_mug_mean" in c:
        parts.append(f"almonds {c['in_mug_mean']:g} in / {c['spilled_mean']:g} spilled / "
                     f"{c['in_bottle_mean']:g} in bottle")
    if "in_distractor_mean" in c:
        parts.append(f"{c['in_distractor_mean']:g} in the distractor")
    if "correct_mug" in c:
        lo, hi = c["correct_mug_ci95"]
        parts.append(f"correct mug {c['correct_mug']} [{lo:.2f}, {hi:.2f}]")
    for name, f in (c.get("attention_frames") or {}).items():
        if f.get("share") is not None:
            parts.append(f"attention on the {name} in {f['share']:.0%} of {f['seen']} seen frames "
                         f"(lowest rollout {f['lowest_rollout_share']:.0%}; hidden in "
                         f"{f['hidden']})")
    if "almonds_mean" in c:
        parts.append(f"{c['almonds_mean']:g} almonds on average")
    if c.get("diverged"):
        parts.append(f"{c['diverged']} rollout(s) diverged (a non-finite simulation; counted "
                     "as failed, left out of the almond means)")
    return "; ".join(parts)


def render_markdown(table: dict) -> str:
    lines = [
        "# The paper's experiment table, measured",
        "",
        "Written by `objattn paper-table` (`bash scripts/reproduce_paper.sh`); "
        "each row's result is cached in `docs/results/rows/<row>.json`. "
        f"Measured rows: {table['rows_measured']} of {table['rows_total']}; "
        f"their wall time summed: {table['wall_s_sum_of_rows'] / 60:.1f} min. k/n with the "
        "Wilson 95 % interval; pour success = more almonds in the target mug than spilled "
        "(almonds in another mug count as spilled). Pour and sweep rows run on the test split "
        f"(`objattn evaluate --split {table.get('split', SPLIT)}`): placements uniform over "
        "each region from a seed stream that no other command uses by default and on which "
        "nothing was designed or tuned; clutter, distractors and the other mugs are drawn "
        "afresh at every placement (`--redraw_layout`). A cached row is reused only while "
        "its command, the hashes of every file it reads and the code version are unchanged.",
        "",
        "| row | paper | goal | measured: k/n = rate [95 % CI] | details | commit |",
        "|---|---|---|---|---|---|",
    ]
    for r in table["rows"]:
        if r["status"] != "measured":
            lines.append(f"| {r['what']} | | | **{r['status']}** | {r['reason'] or ''} | |")
            continue
        for c in r["cells"]:
            lines.append(f"| {c['label']} | {c['paper']} | {c['goal']} | {_fmt_cell(c)} | "
                         f"{_extras(c)} | `{(r['commit'] or '')[:10]}` |")
    summary = table.get("summaries") or summaries(table)
    if summary:
        lines += ["", "## Per scene and method: the worst cell", "",
                  "Cells of one scene share their placements, so their rollouts are not "
                  "independent and are never added up; a scene is summarised by its worst "
                  "cell (with its own interval) and the cells that reach the goal.", "",
                  "| scene | method | cells | worst cell | rate [95 % CI] | cells at the goal |",
                  "|---|---|---|---|---|---|"]
        for s_ in summary:
            lo, hi = s_["worst_ci95"]
            lines.append(f"| {s_['scene']} | {s_['series']} | {s_['cells']} | "
                         f"{s_['worst_label']} | {s_['worst_k']}/{s_['worst_n']} = "
                         f"{s_['worst_rate']:.2f} [{lo:.2f}, {hi:.2f}] | "
                         f"{s_['at_goal'] if s_['at_goal'] is not None else '-'} |")
    lines += ["", "## Commands", ""]
    for r in table["rows"]:
        took = f" ({r['wall_s'] / 60:.1f} min)" if r.get("wall_s") else ""
        seeds = f"; seeds {json.dumps(r['seeds'])}" if r.get("seeds") else ""
        lines.append(f"- `{r['row']}` ({r['status']}{took}{seeds}): `{r['command']}`")
    return "\n".join(lines) + "\n"
