"""The searching sweep teacher: per layout, the first of a fixed list of
plan variants whose full-contact rollout sweeps the orange into the pan.

The plan teacher (tasks/sweep/expert.plan_sweep, tracked by the expert's
inverse-dynamics controller) is one open-loop plan made from the true poses.
It misses a layout in two ways: the cleared plan's IK has no solution (the
orange far to the right with the pan to its left: the wrist would lie
0.45-0.52 m right of the robot, pointing left), or the push under real
contact leaves the orange outside the pan (a steep push, an orange that
rolls along the pan's side wall). Different plans fail on different
layouts, so the teacher tries each `SweepPlanVariant` of its list in turn
in the layout's own world (true poses, real contact, the same simulator the
samples run in) and keeps the first that sweeps. This is trajectory
optimisation by a deterministic shooting search over K plans with the
simulator as the model: a teacher for one layout at training time (what
GPS's local controllers are), not a policy. When no variant sweeps, it
keeps the first variant that plans (the plain plan where it exists), so
every plannable layout still has a nominal.

The robust search (`PlanSearch` with draws > 0) ranks instead: every
variant that sweeps is rolled out `draws` more times with Gaussian torque
noise added to its tracking torque, and the one whose noisy rollouts sweep
most is kept (ties: the earlier in the list). The network that imitates
the nominal makes torque errors of that kind, so a plan whose sweep
survives them is one the policy can keep.

`search_job` runs one layout's search in any worker (executor.map_jobs).
"""

from __future__ import annotations

import dataclasses

from drake_objattn.tasks.sweep.expert import START_BEHIND, SWEEP_POSTURE


@dataclasses.dataclass(frozen=True)
class SweepPlanVariant:
    """One cleared sweep plan's keyword arguments (tasks/sweep/expert.plan_sweep):
    `across` [m] aims the plan that far to the left of the orange along the
    push (plan_sweep's orange_error across), `start_behind` [m] where the
    brush goes down behind it, `turn_start` the part of the brush's turn
    toward the pan made before it goes down, `free_posture` drops the pull
    toward SWEEP_POSTURE (each keyframe's IK from the one before)."""

    name: str
    across: float = 0.0
    start_behind: float = START_BEHIND
    turn_start: float = 0.0
    free_posture: bool = False

    def plan_kwargs(self) -> dict:
        return {"orange_error": (0.0, float(self.across)), "start_behind": float(self.start_behind),
                "turn_start": float(self.turn_start),
                "posture": None if self.free_posture else SWEEP_POSTURE}

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


#: The plan GPS's nominal was before the search (the cleared plan).
PLAN = SweepPlanVariant("plan")

#: Every variant by name (benchmarks/expert_sweep.py --variants).
VARIANTS = {v.name: v for v in (
    PLAN,
    SweepPlanVariant("left10", across=0.01),
    SweepPlanVariant("left20", across=0.02),
    SweepPlanVariant("right10", across=-0.01),
    SweepPlanVariant("behind45", start_behind=0.045),
    SweepPlanVariant("behind70", start_behind=0.07),
    SweepPlanVariant("oblique30", turn_start=0.3),
    SweepPlanVariant("oblique50", turn_start=0.5),
    SweepPlanVariant("free", free_posture=True),
    SweepPlanVariant("oblique15", turn_start=0.15),
    SweepPlanVariant("oblique40", turn_start=0.4),
    SweepPlanVariant("oblique30_left10", across=0.01, turn_start=0.3),
    SweepPlanVariant("oblique30_left20", across=0.02, turn_start=0.3),
    SweepPlanVariant("oblique30_right10", across=-0.01, turn_start=0.3),
    SweepPlanVariant("oblique30_behind70", start_behind=0.07, turn_start=0.3),
    SweepPlanVariant("left30", across=0.03),
    SweepPlanVariant("oblique15_left10", across=0.01, turn_start=0.15),
    SweepPlanVariant("oblique15_left20", across=0.02, turn_start=0.15),
    SweepPlanVariant("oblique15_left30", across=0.03, turn_start=0.15),
)}

#: The searching teacher's list, in the order tried. Chosen on held-out
#: layouts 500..563 and 600..727 of diagrams/sweep.yaml (192; the paper
#: table's test split not looked at), each variant alone
#: (benchmarks/expert_sweep.py --teacher search --variants NAME
#: --first_position 500 --positions 64, and 600 / 128): the plain plan
#: sweeps 141/192, oblique15 160, oblique30 152, oblique50 133, free 147,
#: left10 147, left20 145, right10 131, behind45 141, behind70 147,
#: oblique40 145, oblique30 with left10 / left20 / right10 / behind70 153 /
#: 145 / 156 / 152. The order is the greedy cover of those layouts: 160,
#: 170, 174, 176, 177, 178, 179 after each variant; all 15 sweep 179/192.
#: The brush turned 15 % toward the pan before it goes down is the best
#: single plan (the arm reaches the far-right oranges pushed to the left,
#: which the square brush's IK misses).
SEARCH_VARIANTS = tuple(VARIANTS[n] for n in ("oblique15", "free", "oblique50", "oblique30",
                                              "left20", "plan", "right10"))


def variants_named(text: str) -> tuple:
    """The VARIANTS named in `text` (comma-separated), in its order; a
    ValueError naming the unknown ones (or the empty list) otherwise."""
    names = [n.strip() for n in str(text).split(",") if n.strip()]
    unknown = [n for n in names if n not in VARIANTS]
    if unknown or not names:
        raise ValueError(f"--variants {text!r}: unknown {unknown or 'empty list'}; "
                         f"known: {', '.join(VARIANTS)}")
    return tuple(VARIANTS[n] for n in names)


@dataclasses.dataclass(frozen=True)
class PlanSearch:
    """The searching teacher's settings: `variants` tried in order; with
    `draws` > 0 each one that sweeps is rolled out `draws` more times with
    torque noise of `noise` times each joint's effort limit (held for each
    control period) and the one whose noisy rollouts sweep most is kept,
    ties to the earlier; with draws 0 the first that sweeps."""

    variants: tuple = SEARCH_VARIANTS
    noise: float = 0.0
    draws: int = 0

    def __post_init__(self):
        if not self.variants:
            raise ValueError("PlanSearch needs at least one plan variant")
        if not 0.0 <= float(self.noise) <= 0.5:
            raise ValueError(f"PlanSearch noise={self.noise!r} must lie in [0, 0.5]")
        if int(self.draws) != self.draws or not 0 <= self.draws <= 10:
            raise ValueError(f"PlanSearch draws={self.draws!r} must be an integer in [0, 10]")
        if self.draws > 0 and self.noise == 0.0:
            raise ValueError("PlanSearch draws > 0 needs noise > 0")

    @classmethod
    def of(cls, search) -> PlanSearch:
        """`search` itself when it is a PlanSearch, else the first-that-sweeps
        search over the sequence of variants it is."""
        return search if isinstance(search, cls) else cls(tuple(search))

    def as_dict(self) -> dict:
        return {"variants": [v.name for v in self.variants], "noise": float(self.noise),
                "draws": int(self.draws)}


#: The robust search's setting: 2 draws at 1 % of the effort limits, the
#: size of torque error benchmarks/sweep_plan_noise.py measured plans on.
ROBUST_SEARCH = PlanSearch(SEARCH_VARIANTS, noise=0.01, draws=2)


@dataclasses.dataclass(frozen=True)
class SearchResult:
    """The variant kept for one layout (None: none plans), its rollout's
    outcome row (tasks/sweep/success.SweepOutcome.as_dict, or
    {"success": False, "unreachable": why}) and every variant's row tried."""

    variant: SweepPlanVariant | None
    outcome: dict
    tried: list

    @property
    def success(self) -> bool:
        return bool(self.outcome.get("success", False))


def plan_rollout(scenario, variant: SweepPlanVariant, *, torque_noise: float = 0.0,
                 seed: int = 0) -> dict:
    """The outcome row of `variant`'s plan tracked for the episode in the
    layout's world (no camera), or {"success": False, "unreachable": why}.
    `torque_noise`: the tracking torque perturbed by that share of the effort
    limits (build_expert_rig), drawn from `seed`."""
    from pydrake.common import RandomGenerator
    from pydrake.systems.analysis import Simulator

    from drake_objattn.tasks.collect_demos import build_expert_rig
    from drake_objattn.tasks.planning import PlanningError
    from drake_objattn.tasks.sweep.success import sweep_objects, sweep_outcome
    from drake_objattn.timing import EPISODE_S

    fruit, pan = sweep_objects(scenario)
    try:
        rig = build_expert_rig(scenario, None, sweep_variant=variant, camera=False,
                               torque_noise=torque_noise)
    except PlanningError as e:
        return {"success": False, "unreachable": str(e)}
    simulator = Simulator(rig.diagram)
    if torque_noise > 0.0:
        rig.diagram.SetRandomContext(simulator.get_mutable_context(), RandomGenerator(int(seed)))
    context = rig.parts.plant.GetMyContextFromRoot(simulator.get_context())
    simulator.AdvanceTo(EPISODE_S)
    return sweep_outcome(rig.parts.plant, context, rig.parts.world, fruit=fruit,
                         dustpan=pan).as_dict()


def search_teacher(scenario, variants=SEARCH_VARIANTS, *, seed: int = 0) -> SearchResult:
    """The searching teacher on `scenario` (one layout). `variants`: a
    PlanSearch, or a sequence of variants (the first that sweeps is kept).
    When none sweeps, the first that plans, with its outcome. `seed` draws
    the robust search's noise (draw j of variant i: seed * 1000 + 10 * i + j)."""
    search = PlanSearch.of(variants)
    tried, fallback, best = [], None, None
    for i, variant in enumerate(search.variants):
        row = {"variant": variant.name, **plan_rollout(scenario, variant)}
        tried.append(row)
        if row["success"]:
            if search.draws == 0:
                return SearchResult(variant, row, tried)
            row["noisy_swept"] = int(sum(
                plan_rollout(scenario, variant, torque_noise=search.noise,
                             seed=int(seed) * 1000 + 10 * i + j)["success"]
                for j in range(search.draws)))
            if best is None or row["noisy_swept"] > best[1]["noisy_swept"]:
                best = (variant, row)
        elif fallback is None and "unreachable" not in row:
            fallback = (variant, row)
    if best is not None:
        return SearchResult(best[0], best[1], tried)
    if fallback is None:
        return SearchResult(None, tried[0], tried)
    return SearchResult(fallback[0], fallback[1], tried)


def search_job(job) -> SearchResult:
    """search_teacher in any worker: job = (layout scenario, PlanSearch or
    variants[, seed])."""
    scenario, search, *seed = job
    return search_teacher(scenario, search, seed=seed[0] if seed else 0)
