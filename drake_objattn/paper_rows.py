"""The paper table's rows: each experiment's command (an `objattn`
subcommand or a benchmark script; its JSON read from stdout), the parser
that turns that JSON into cells (k/n with the Wilson 95 % interval, beside
the paper's number and the goal), and the commands that make a missing input
file (`MAKE`). The pour and sweep rows run on the test split (SPLIT), 32
placements per cell (POSITIONS; the sweep's two headline rows 64,
SWEEP_POSITIONS); every method is measured in every pour scene (SCENES x
METHODS)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

#: The mug presets of the pouring figure, training mug first.
MUGS = ("brown", "pink", "white", "blue", "black_and_white", "tall_green", "short_red")
#: The baselines' mugs: the training mug and two unseen ones (a clutter cell
#: costs about 7 s of a core per rollout, so 32 placements x 7 mugs x 3
#: methods x 3 scenes does not fit one run of the table; ours is measured on
#: every mug, the claim being that it pours into every one).
BASELINE_MUGS = ("brown", "pink", "white")


#: Placements per cell, on the test split (SPLIT).
POSITIONS = 32


SPLIT = "test"

#: Layouts of the sweep's headline rows (vision against none): 64, the
#: count the sweep's goals are set on; at 32 the two Wilson intervals of a
#: 0.6 and a 0.35 still overlap.
SWEEP_POSITIONS = 64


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
    # scripts/reproduce_rawpixels_clutter.sh
    "models/perception/rawpixels_clutter.pt": [
        objattn("pretrain-rawpixels", "--scenario_file", "diagrams/pour_clutter_demos.yaml",
                "--redraw_clutter_every", "10", "--out", "models/perception/rawpixels_clutter.pt",
                "--epochs", "4", "--threads", "1", "--quiet", "--json")],
    "policies/pour_rawpixels_clutter.pt": [
        objattn("train-policy", "--task", "pour", "--rawpixels",
                "models/perception/rawpixels_clutter.pt", "--scenario_file",
                "diagrams/pour_clutter_demos.yaml", "--conditions", "16", "--redraw_layout",
                "--out", "policies/pour_rawpixels_clutter.pt", "--workers", "1", "--quiet",
                "--json")],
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
        from drake_objattn.tasks.success_cells import wilson_interval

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
    """The sweep's evaluate JSON: every cell it reports (one per fruit variant
    and, with several, the whole as "all")."""
    def parse(result: dict) -> list:
        return [_cell(f"{label}" + ("" if len(result["cells"]) == 1 else f" ({name})"),
                      paper, goal, c["k"], c["n"], c["ci95"],
                      **({"series": series} if series else {}),
                      **({"attention_frames": c["attention_frames"]}
                         if c.get("attention_frames") else {}))
                for name, c in {**result["cells"],
                                **({"all": result["overall"]} if "overall" in result
                                   else {})}.items()]
    return parse


def _sweep_evaluate(policy: str, scene: str = "diagrams/sweep.yaml",
                    positions: int = SWEEP_POSITIONS) -> tuple:
    """evaluate of a sweep policy at the table's layouts (the test split)."""
    return _evaluate("--policy", policy, "--scenario_file", scene, positions=positions)


def _evaluate(*args, replay_dir: str = "none", positions: int = POSITIONS) -> tuple:
    return objattn("evaluate", *args, "--split", SPLIT, "--positions", str(positions),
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
            mugs = MUGS if method == "ours" else BASELINE_MUGS
            rows.append(Row(
                f"{scene}_{method}", f"pour, {label}, {scene_label}",
                _evaluate("--policy", policy, *scene_args, "--mugs", ",".join(mugs),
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


def _citrus_sweep_rows() -> list:
    """The paper's citrus sweep: the sweep policy with the citrus-broadened
    attention sweeps a lemon or a lime alone, among an apple, an apricot and
    the purple cup (which the paper's policy ignored), and among the orange
    and green cups (which confused it); distractors drawn afresh per layout."""
    scenes = (("sweep_citrus", "diagrams/eval_sweep_citrus.yaml", "alone", "", "measured"),
              ("sweep_citrus_distractors", "diagrams/eval_sweep_citrus_distractors.yaml",
               "among an apple, an apricot and the purple cup", "robust", ">= 0.75"),
              ("sweep_citrus_cups", "diagrams/eval_sweep_citrus_cups.yaml",
               "among the orange and green cups", "confused", "measured"))
    return [Row(key, f"sweep citrus, ours, {what}",
                _evaluate("--policy", "policies/sweep.pt", "--attention",
                          "attention/sweep_citrus_dustpan.pt", "--scenario_file", scene,
                          "--redraw_layout"),
                sweep_cells(f"sweep citrus, ours, {what}", paper, goal, "ours"),
                needs=("policies/sweep.pt", "attention/sweep_citrus_dustpan.pt"),
                group="citrus")
            for key, scene, what, paper, goal in scenes]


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
    Row("sweep_moving_ours", "sweep, ours, the dustpan moved 5-10 cm in the first half",
        _sweep_evaluate("policies/sweep.pt", "diagrams/sweep_moving_dustpan.yaml", POSITIONS),
        sweep_cells("sweep, ours, moving dustpan", "qualitative", ">= 0.6", "ours"),
        needs=("policies/sweep.pt",), group="sweep"),
    Row("sweep_moving_novision", "sweep, no vision, the dustpan moved 5-10 cm in the first half",
        _sweep_evaluate("policies/sweep_novision.pt", "diagrams/sweep_moving_dustpan.yaml",
                        POSITIONS),
        sweep_cells("sweep, no vision, moving dustpan", "", "measured", "no vision"),
        needs=("policies/sweep_novision.pt",), group="sweep"),
    Row("citrus", "citrus attention (argmax on the fruit), after broadening",
        objattn("eval-attention", "--attention", "attention/sweep_citrus_dustpan.pt",
                "--scenario_file", "diagrams/eval_citrus.yaml", "--targets", "fruit,dustpan",
                "--episodes", "60", "--workers", "2", "--quiet", "--json"),
        attention_cells({"fruit:lemon": ("citrus attention: lemon", "qualitative", ">= 0.9"),
                         "fruit:lime": ("citrus attention: lime", "qualitative", ">= 0.9"),
                         "fruit:orange": ("citrus attention: orange", "qualitative", "")}),
        needs=("attention/sweep_citrus_dustpan.pt",), group="citrus"),
    *_citrus_sweep_rows(),
)
