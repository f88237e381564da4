"""`objattn` commands of the policy: guided policy search, closed-loop evaluation, the paper's table."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from drake_objattn.commands.arguments import (
    add_executor_args,
    add_report_args,
    add_scenario_args,
    load_scenario_args,
)
from drake_objattn.errors import (
    UserError,
    float_in,
    int_at_least,
    layer_widths,
    scale_list,
)

unit_interval = float_in(0.0, 1.0)
init_variance = float_in(1e-6, 100.0)


def _task_scenario_default(args):
    """train-policy without --scenario_file: the shipped scenario of --task
    (diagrams/pour.yaml or diagrams/sweep.yaml). A --scenario_file given is
    kept as given (a mismatch with --task is refused by the caller)."""
    from drake_objattn.resources import scenario_path

    if args.scenario_file is None:
        args.scenario_file = scenario_path(getattr(args, "task", "pour"))
    return args


#: train-policy's defaults where a flag is not given (None: MdgpsConfig's,
#: or the network's own); the sweep's recipe (tasks/sweep/gps.SWEEP_RECIPE)
#: overrides them for --task sweep.
TRAIN_DEFAULTS = {"conditions": 8, "samples": 5, "iterations": 20, "hidden": None,
                  "train_steps": None, "first_train_steps": None,
                  "dynamics_mean_residual": False, "init_var": None,
                  "freeze_controllers": False}


def check_policy_inputs(args) -> None:
    """train-policy sees exactly one of --attention, --no_vision, --rawpixels."""
    given = [name for name, on in (("--attention", args.attention is not None),
                                   ("--no_vision", args.no_vision),
                                   ("--rawpixels", args.rawpixels is not None)) if on]
    if len(given) != 1:
        raise UserError("give --attention FILE, --rawpixels FILE (the raw-pixel baseline) or "
                        "--no_vision (the baseline without nu)"
                        + (f", not {' and '.join(given)} together" if given else ""))


def cmd_train_policy(args) -> int:
    from drake_objattn.gps.mdgps_state import MdgpsConfig
    from drake_objattn.tasks.train_policy import train_policy

    check_policy_inputs(args)
    if args.rawpixels is not None and args.task != "pour":
        raise UserError(f"--rawpixels: the raw-pixel baseline is built for --task pour, not "
                        f"{args.task}")
    if args.redraw_layout and args.task != "pour":
        raise UserError(f"--redraw_layout: the conditions' own layouts are for --task pour, not "
                        f"{args.task}")
    if args.teacher is not None and (args.task != "sweep" or args.method == "dagger"
                                     or args.object_state):
        raise UserError(f"--teacher {args.teacher}: the plan, search or robust nominal is for "
                        "MDGPS on --task sweep without --object_state")
    if args.object_state and (args.task != "sweep" or args.method == "dagger"):
        raise UserError("--object_state: the local controllers that see the orange are MDGPS's "
                        "for --task sweep")
    if tuple(args.mug_scales) != (1.0,) and args.task != "pour":
        raise UserError(f"--mug_scales: the scaled training mugs are for --task pour, not "
                        f"{args.task}")
    from drake_objattn.tasks.scenario_checks import check_task_scenario

    scenario = load_scenario_args(_task_scenario_default(args))
    if scenario.task != args.task:
        raise UserError(f"--task {args.task}: the scenario is a {scenario.task} scenario "
                        f"(task: {scenario.task!r}); give a {args.task} --scenario_file")
    check_task_scenario(scenario)
    if args.method == "dagger":
        return _train_dagger(args, scenario)
    for flag in ("beta_decay", "noise"):
        if getattr(args, flag) is not None:
            raise UserError(f"--{flag}: a DAgger option; give --method dagger")
    recipe = dict(TRAIN_DEFAULTS)
    if args.task == "sweep":
        from drake_objattn.tasks.sweep.gps import SWEEP_RECIPE

        recipe.update(SWEEP_RECIPE)
    recipe.update({k: getattr(args, k) for k in recipe if getattr(args, k) is not None})
    steps = {k: recipe[k] for k in ("train_steps", "first_train_steps", "init_var")
             if recipe[k] is not None}
    config = MdgpsConfig(iterations=recipe["iterations"], samples=recipe["samples"],
                         dynamics_mean_residual=recipe["dynamics_mean_residual"],
                         freeze_controllers=recipe["freeze_controllers"], **steps)
    summary = train_policy(scenario, out=args.out, attention=args.attention,
                           rawpixels=args.rawpixels,
                           conditions=recipe["conditions"], seed=args.seed, config=config,
                           progress=not args.quiet, log=lambda m: print(m, file=sys.stderr),
                           workers=args.workers, mug_scales=args.mug_scales,
                           hidden=recipe["hidden"], keep_iterations=args.keep_iterations,
                           redraw_layout=args.redraw_layout,
                           object_state=args.object_state,
                           plan_search=_plan_search(recipe, args))
    if args.plot:
        from drake_objattn.plots import plot_gps_history

        summary["plot"] = str(plot_gps_history(summary["history"], args.plot,
                                               title=f"MDGPS, {args.out}"))
    print(json.dumps(summary, indent=None if args.json else 2))
    return 0


def _plan_search(recipe: dict, args):
    """The sweep's searching teacher's plan variants (tasks/sweep/plan_variants),
    or None for the cleared plan: the recipe's "teacher" (SWEEP_RECIPE's, or
    --teacher)."""
    if recipe.get("teacher") not in ("search", "robust") or args.object_state:
        return None
    from drake_objattn.tasks.sweep.plan_variants import ROBUST_SEARCH, PlanSearch

    return ROBUST_SEARCH if recipe["teacher"] == "robust" else PlanSearch()


def _train_dagger(args, scenario) -> int:
    """train-policy --method dagger (the sweep): tasks/sweep/train_dagger.py."""
    if args.task != "sweep":
        raise UserError(f"--method dagger: the re-planning teacher is the sweep's, not "
                        f"--task {args.task}")
    given = [f for f, on in (("--samples", args.samples is not None),
                             ("--init_var", args.init_var is not None),
                             ("--dynamics_mean_residual", bool(args.dynamics_mean_residual)),
                             ("--freeze_controllers", bool(args.freeze_controllers)),
                             ("--plot", args.plot is not None)) if on]
    if args.rawpixels is not None or given:
        raise UserError(f"{(given or ['--rawpixels'])[0]}: not a DAgger option (--method "
                        "dagger takes --attention or --no_vision, --conditions, --iterations, "
                        "--beta_decay, --noise, --hidden, --first_train_steps, --train_steps)")
    from drake_objattn.tasks.sweep.dagger import DAGGER_RECIPE
    from drake_objattn.tasks.sweep.train_dagger import DaggerConfig, train_dagger

    recipe = dict(DAGGER_RECIPE)
    recipe.update({k: getattr(args, k) for k in (*recipe, "noise")
                   if getattr(args, k) is not None})
    summary = train_dagger(scenario, out=args.out, attention=args.attention,
                           config=DaggerConfig(**recipe), seed=args.seed, workers=args.workers,
                           progress=not args.quiet, log=lambda m: print(m, file=sys.stderr),
                           keep_iterations=args.keep_iterations)
    print(json.dumps(summary, indent=None if args.json else 2))
    return 0


def prestart_evaluate(args) -> None:
    """Starts the rollout workers (their imports and models) while this
    process loads the scenario and makes the jobs (executor.prestart)."""
    if args.workers > 1:
        import functools

        from drake_objattn import executor
        from drake_objattn.tasks.rollout import WORKER_MODULES, warm_rollout_worker

        attention = None if args.attention is None else str(args.attention)
        executor.prestart(args.workers, functools.partial(warm_rollout_worker,
                                                          str(args.policy), attention),
                          preload=WORKER_MODULES)


def cmd_evaluate(args) -> int:
    from drake_objattn.tasks.evaluate_policy import evaluate_policy

    replay_dir = None if str(args.replay_dir).lower() == "none" else Path(args.replay_dir)
    mugs = [m for m in args.mugs.split(",") if m] if args.mugs else None
    result = evaluate_policy(args.policy, load_scenario_args(args), mugs=mugs,
                             positions=args.positions, attention=args.attention,
                             replay_dir=replay_dir, overlay=args.overlay,
                             progress=not args.quiet, workers=args.workers,
                             redraw_layout=args.redraw_layout,
                             first_position=args.first_position,
                             training_layouts=args.training_layouts, split=args.split)
    if args.plot:
        from drake_objattn.plots import plot_success

        result["plot"] = str(plot_success(result, args.plot))
    if args.json:
        print(json.dumps(result))
        return 0
    for row in result["rollouts"]:
        if result.get("task") == "sweep":
            print(f"sweep, {row['mug']} at layout {row['position']} "
                  f"(orange x {row['layout'][0]:.3f}, y {row['layout'][1]:.3f}; dustpan x "
                  f"{row['layout'][3]:.3f}, y {row['layout'][4]:.3f}): "
                  f"{'SUCCESS' if row['success'] else 'failure'}: the orange's centre "
                  f"{row['behind_lip_m'] * 100:.1f} cm behind the lip "
                  f"(real-time factor {row['realtime_factor']:.2f})"
                  + (f"; replay {row['replay']}" if "replay" in row else ""))
            continue
        print(f"pour, {row['mug']} mug at position {row['position']} "
              f"(x {row['mug_xy_yaw'][0]:.3f}, y {row['mug_xy_yaw'][1]:.3f}): "
              f"{'SUCCESS' if row['success'] else 'failure'}: {row['in_mug']} almonds in the "
              f"mug, {row['spilled']} spilled, {row['in_bottle']} still in the bottle "
              f"(real-time factor {row['realtime_factor']:.2f})"
              + (f"; replay {row['replay']}" if "replay" in row else ""))
    if result["overlay"]:
        print(f"attention overlay: {result['overlay']}")
    if result.get("plot"):
        print(f"success plot: {result['plot']}")
    print("success: " + ", ".join(f"{mug} {rate:.0%}" for mug, rate in result["success"].items())
          + f" over {result['positions']} position(s)")
    return 0


def cmd_paper_table(args) -> int:
    from drake_objattn.paper_table import ROWS, paper_table

    if args.list:
        for row in ROWS:
            print(f"{row.key}: {row.what}: python {' '.join(row.command)}")
        return 0
    table = paper_table(Path("."), rows=args.rows.split(",") if args.rows else None,
                        force=args.force, progress=not args.quiet,
                        log=lambda m: print(m, file=sys.stderr))
    if args.json:
        print(json.dumps(table))
        return 0
    for row in table["rows"]:
        cells = "; ".join(f"{c['label']} {c['k']}/{c['n']}" for c in row["cells"])
        print(f"{row['row']}: {row['status']}" + (f": {cells}" if cells else "")
              + (f" ({row['reason']})" if row["reason"] else ""))
    print(f"table: docs/results/paper_table.md, docs/results/paper_table.json; figure "
          f"{table['figure']}; this run took {table['this_run_wall_s'] / 60:.1f} min")
    return 0


def add_parsers(sub) -> None:
    """This group's subcommands on the `objattn` parser's subparsers `sub`."""
    p = sub.add_parser("train-policy", help="guided policy search (MDGPS) for the torque policy")
    add_scenario_args(p)
    p.add_argument("--task", default="pour",
                   help="pour or sweep (sweep: default --scenario_file diagrams/sweep.yaml)")
    p.set_defaults(scenario_file=None)  # the task's own scenario (_task_scenario_default)
    p.add_argument("--attention", type=Path, default=None,
                   help="frozen attention file whose hard-argmax box nu the policy sees")
    p.add_argument("--no_vision", action="store_true", help="the baseline: nu left out")
    p.add_argument("--method", choices=("mdgps", "dagger"), default="mdgps",
                   help="mdgps (default): guided policy search with local controllers; "
                        "dagger (--task sweep): the policy supervised by the re-planning "
                        "teacher on the states it visits itself (tasks/sweep/dagger.py)")
    p.add_argument("--beta_decay", type=unit_interval, default=None,
                   help="--method dagger: the teacher's share of the applied torque in "
                        "iteration i is beta_decay**i (default 0.5)")
    p.add_argument("--noise", type=unit_interval, default=None,
                   help="--method dagger: perturb the applied torque by this share of each "
                        "joint's effort limit (DART; default 0), the labels unperturbed")
    p.add_argument("--rawpixels", type=Path, default=None,
                   help="the raw-pixel baseline (Levine et al. 2016): this pretrain-rawpixels "
                        "file's frozen conv feature points in place of nu, a 2x40 network")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--conditions", type=int_at_least(1, 64), default=None,
                   help="mug positions (sweep: layouts) to train on (default 8; the sweep 60)")
    p.add_argument("--mug_scales", type=scale_list, default=(1.0,),
                   help="comma-separated uniform scales of the training mug, given to the "
                        "conditions in turn (e.g. 0.75,1,1.3: three rim heights)")
    p.add_argument("--iterations", type=int_at_least(1, 1000), default=None,
                   help="MDGPS iterations (default 20; the sweep 1)")
    p.add_argument("--samples", type=int_at_least(1, 100), default=None,
                   help="rollouts per condition and iteration (default 5, the sweep's too)")
    p.add_argument("--init_var", type=init_variance, default=None,
                   help="the initial local controllers' covariance [(N m)^2], largest joint: "
                        "how far the samples spread about the nominal (MdgpsConfig.init_var, "
                        "default 0.2)")
    p.add_argument("--train_steps", type=int_at_least(1, 1000000), default=None,
                   help="S-step minibatch steps per iteration after the first (default 1000; "
                        "the sweep 5000)")
    p.add_argument("--first_train_steps", type=int_at_least(1, 1000000), default=None,
                   help="S-step minibatch steps of iteration 0 (default 3000; the sweep 20000)")
    p.add_argument("--hidden", type=layer_widths, default=None,
                   help="the policy's hidden-layer widths, comma-separated (default 80,80,80,80, "
                        "the paper's; the sweep 160,160,160,160; the raw-pixel baseline 40,40)")
    p.add_argument("--dynamics_mean_residual", action="store_true", default=None,
                   help="shift each C-step's local dynamics through the samples' mean "
                        "transition (what contact adds to the arm-only linearisation; "
                        "MdgpsConfig.dynamics_mean_residual)")
    p.add_argument("--freeze_controllers", action="store_true", default=None,
                   help="no C-step: after iteration 0 the initial local controllers label the "
                        "states the policy visits itself (DAgger with their feedback as the "
                        "expert; MdgpsConfig.freeze_controllers)")
    p.add_argument("--plot", type=Path, default=None,
                   help="write cost, KL and step multiplier per iteration as a PNG here")
    p.add_argument("--redraw_layout", action="store_true",
                   help="pour: each condition's other objects and clutter drawn from a seed of "
                        "its own (the scenario's random_seed and the condition index), the odd "
                        "conditions the bare table (default: all share the scenario's layout)")
    p.add_argument("--object_state", action="store_true",
                   help="sweep: the local controllers act on the arm, the orange (centre, "
                        "velocity) and the dustpan's pose (ground truth, training only), their "
                        "cost re-aims the push at the orange (tasks/sweep/object_gps.py); the "
                        "policy's inputs do not change (default: the arm alone)")
    p.add_argument("--teacher", choices=("plan", "search", "robust"), default=None,
                   help="sweep: the local controllers' nominal is the cleared plan (plan), "
                        "the searching teacher's, the first plan variant that sweeps in the "
                        "layout's world (search, tasks/sweep/plan_variants.py; a layout none "
                        "sweeps is replaced by the next grid's), or the variant among those "
                        "that sweep whose rollouts with 1 %% torque noise sweep most (robust); "
                        "default: SWEEP_RECIPE's")
    p.add_argument("--keep_iterations", action="store_true",
                   help="also write the policy after every iteration (OUT's stem.itN.pt), to "
                        "rank the checkpoints with evaluate on layouts of their own")
    p.add_argument("--seed", type=int_at_least(0), default=None,
                   help="default: the scenario's random_seed")
    add_executor_args(p)
    add_report_args(p)
    p.set_defaults(func=cmd_train_policy)

    p = sub.add_parser("evaluate", help="pour success of a policy in the closed loop, per mug")
    add_scenario_args(p)
    p.add_argument("--policy", type=Path, required=True)
    p.add_argument("--attention", type=Path, default=None,
                   help="default: the attention file the policy was trained with")
    p.add_argument("--mugs", default=None,
                   help="comma-separated mug presets that replace the target mug in turn "
                        "(default: the scenario's own target, a mug or a container mesh)")
    p.add_argument("--positions", type=int_at_least(1, 1000), default=8,
                   help="held-out mug positions per mug")
    p.add_argument("--first_position", type=int_at_least(0, 100000), default=0,
                   help="start at this held-out position of the same draw (e.g. 16 with "
                        "--positions 32: layouts the paper table's 16 do not include)")
    p.add_argument("--redraw_layout", action="store_true",
                   help="draw the other objects (distractors, clutter) afresh at each "
                        "position, from the position's own seed (default: one layout)")
    p.add_argument("--split", choices=("heldout", "test"), default="heldout",
                   help="which placements: heldout (default; for design, tuning and "
                        "checkpoints) or test (the paper table's own, drawn from a seed no "
                        "other command uses; keep it untouched)")
    p.add_argument("--training_layouts", action="store_true",
                   help="sweep: evaluate on the policy's own GPS training layouts (from "
                        "--first_position on) instead of held-out ones")
    p.add_argument("--replay_dir", default="results/eval",
                   help="write a Meshcat replay of one rollout per mug here "
                        "(default results/eval; 'none' for no replays)")
    p.add_argument("--overlay", type=Path, default=None,
                   help="write the first rollout's attention overlay (PNG) here")
    p.add_argument("--plot", type=Path, default=None,
                   help="write the success per mug as a bar chart (PNG) here")
    add_executor_args(p)
    add_report_args(p)
    p.set_defaults(func=cmd_evaluate, prestart=prestart_evaluate)

    p = sub.add_parser("paper-table",
                       help="run the paper's experiments (training what is missing) and write "
                            "docs/results/paper_table.md/.json and paper_figure.png")
    p.add_argument("--rows", default=None, help="comma-separated row keys (default: all; "
                                                "see --list)")
    p.add_argument("--force", action="store_true", help="rerun rows that are cached")
    p.add_argument("--list", action="store_true", help="list the rows and their commands")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_paper_table)
