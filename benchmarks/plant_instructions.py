"""What the plant's step costs per variant of the contact model, in
instructions (valgrind's callgrind), with the contact solver's iterations.

    python benchmarks/plant_instructions.py --json [--variants shipped,all_wall_supports,...]
        [--window 1.0,1.5]

The closed-loop pour with the shipped policy (held-out position 0) is run
once to record the arm torques at the control rate; then, per variant, the
plant alone (no camera, no perception; the torques replayed, zero-order hold)
is simulated under `valgrind --tool=callgrind` with the instrumentation on
only inside `--window` [s]. Instructions do not depend on what else the
machine runs (CPU time does, by a factor of two on a busy shared machine), so
they compare variants measured hours apart. Per variant: instructions per
simulated second of the window, plant steps, and the SAP solver's Newton
iterations and line-search evaluations per step (callgrind's call counts of
SapSolver::CalcSearchDirectionData and ::CalcCostAlongLine). The replay is
open loop, so a variant that changes the physics sees a slightly different
pour; the window's almond heights are printed beside.

Variants: shipped (the world as it is), before (the world before the speed
work: a vessel touching the table with all its wall boxes, Drake's default
stiction tolerance, 1e-4 m/s, and its default point stiffness for the
almonds), all_wall_supports (only the first of those: all wall boxes, as
before world/families/vessels.SUPPORT_STRIDE), almond_stiffness_default
(only the last: world/scene.ALMOND_STIFFNESS not set),
point (contact_model "point" in place of "hydroelastic_with_fallback": the
same physics, no geometry has hydroelastic properties), similar and sap
(discrete_contact_approximation in place of "lagged"; tamsi too, whose
solver may fail: the row then holds the error), stiction_1e-4 and
stiction_1e-3 (stiction_tolerance [m/s]), near_rigid_2
(sap_near_rigid_threshold 2), penetration_5e-3 (penetration_allowance 5e-3
m instead of 1e-3), no_almonds (the pour without its almonds: what they
cost), closed_loop (the whole closed loop with the shipped policy,
the plant not replayed: the shares of its instructions in the plant's step,
the SAP solver, the geometry query (its collision candidates, the collision
filter's look-ups among them, and the poses' update), Python and the
diagram's dependency tracking; callgrind's
inclusive counts, the largest of a function's recursion levels). Needs
valgrind (apt).
"""

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this checkout's package, whatever is installed

VARIANTS = ("shipped", "before", "all_wall_supports", "point", "similar", "sap",
            "stiction_1e-4", "stiction_1e-3", "almond_stiffness_default", "near_rigid_2",
            "penetration_5e-3", "tamsi", "no_almonds", "closed_loop")
#: Shares of the closed loop's instructions reported (callgrind_annotate's
#: inclusive costs of these functions).
SHARES = {"plant_step": "MultibodyPlant<double>::CalcStepUnrestricted(",
          "sap_solver": "SapSolver<double>::SolveWithGuess(",
          "geometry_query": "MultibodyPlant<double>::CalcGeometryContactData(",
          "collision_candidates": "ProximityEngine<double>::Impl::FindCollisionCandidates(",
          "collision_filter": "CollisionFilter::CanCollideWith(",
          "pose_update": "GeometryState<double>::FinalizePoseUpdate(",
          "python": "_PyEval_EvalFrameDefault",
          "dependency_tracking": "DependencyTracker::NotifySubscribers("}
#: Callgrind function names whose call counts are reported.
COUNTED = {"steps": "MultibodyPlant<double>::CalcStepUnrestricted",
           "newton": "SapSolver<double>::CalcSearchDirectionData",
           "line_search": "SapSolver<double>::CalcCostAlongLine"}


def episode_scenario():
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.pour.conditions import condition_scenario, heldout_positions

    scenario = load_scenario(filename=ROOT / "diagrams" / "pour.yaml")
    return condition_scenario(scenario, heldout_positions(scenario, 1)[0])


def closed_loop_pour(*, fp32: bool = False):
    """(simulator, diagram): the closed-loop pour of the shipped policy,
    initialised, on one torch thread. `fp32`: the perception's fp32 path
    (valgrind does not emulate the AVX-512 instructions of the bf16 one; nu
    then differs in its rounding only)."""
    import dataclasses

    import torch
    from pydrake.systems.analysis import Simulator

    from drake_objattn.closed_loop import MakeClosedLoopDiagram
    from drake_objattn.perception.loaded_models import Perception
    from drake_objattn.tasks.loaded_policy import load_policy_for

    torch.set_num_threads(1)
    episode = episode_scenario()
    loaded = load_policy_for(ROOT / "policies" / "pour.pt", episode)
    perception = loaded.perception
    if fp32:
        perception = Perception(dataclasses.replace(perception.config, bf16=False))
    loop = MakeClosedLoopDiagram(episode, perception=perception,
                                 attention_model=loaded.attention_model, policy=loaded.policy)
    simulator = Simulator(loop.diagram)
    simulator.Initialize()
    return simulator, loop.diagram


def record_torques(duration: float) -> np.ndarray:
    """(steps, 7) arm torques of the closed-loop pour, sampled after each
    policy update."""
    from drake_objattn.timing import CONTROL_DT

    simulator, diagram = closed_loop_pour()
    port = diagram.GetOutputPort("pr2.actuation_applied")
    out = []
    for k in range(int(round(duration / CONTROL_DT))):
        simulator.AdvanceTo(k * CONTROL_DT + 0.0045)
        out.append(np.array(port.Eval(simulator.get_context()), copy=True))
    return np.array(out)


def apply_variant(variant: str, episode):
    """Patches the world builders for `variant` (in this child process only)."""
    import drake_objattn.diagram as diagram
    from drake_objattn.world import scene
    from drake_objattn.world.families import vessels

    if variant in ("all_wall_supports", "before"):
        vessels.SUPPORT_STRIDE = 1
    if variant in ("almond_stiffness_default", "before"):
        scene.ALMOND_STIFFNESS = None  # Drake's default
    if variant == "no_almonds":
        episode.held.num_almonds = 0
    changes = {"point": {"contact_model": "point"},
               "similar": {"discrete_contact_approximation": "similar"},
               "sap": {"discrete_contact_approximation": "sap"},
               "tamsi": {"discrete_contact_approximation": "tamsi"},
               "stiction_1e-4": {"stiction_tolerance": 1e-4},
               "stiction_1e-3": {"stiction_tolerance": 1e-3},
               "before": {"stiction_tolerance": 1e-4},
               "near_rigid_2": {"sap_near_rigid_threshold": 2.0},
               "penetration_5e-3": {"penetration_allowance": 5e-3}}.get(variant, {})
    config = diagram.MultibodyPlantConfig

    def patched(**kwargs):
        made = config(**kwargs)
        for name, value in changes.items():
            setattr(made, name, value)
        return made

    diagram.MultibodyPlantConfig = patched


def child(variant: str, torques_file: str, t0: float, t1: float) -> None:
    """Runs under callgrind: the replayed plant, instrumented in [t0, t1]."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from drake_objattn import diagram as world_diagram
    from drake_objattn.timing import CONTROL_DT

    if variant == "closed_loop":
        return closed_loop_child(t0, t1)
    episode = episode_scenario()
    apply_variant(variant, episode)
    torques = np.load(torques_file)
    builder = DiagramBuilder()
    parts = world_diagram.AddObjAttnWorld(builder, episode, camera=False)
    times = np.arange(len(torques) + 1) * CONTROL_DT + 0.004
    values = np.array([*torques, torques[-1]]).T
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        np.concatenate([[0.0], times]), np.hstack([np.zeros((7, 1)), values]))))
    builder.Connect(source.get_output_port(), parts.actuation_input)
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    simulator.AdvanceTo(t0)
    pid = str(os.getpid())
    subprocess.run(["callgrind_control", "-i", "on", pid], capture_output=True, check=False)
    simulator.AdvanceTo(t1)
    subprocess.run(["callgrind_control", "-i", "off", pid], capture_output=True, check=False)
    plant_context = parts.plant.GetMyContextFromRoot(simulator.get_context())
    heights = [round(float(parts.plant.EvalBodyPoseInWorld(plant_context, a).translation()[2]), 4)
               for a in parts.world.almonds]
    print("ALMOND_Z " + json.dumps(heights), flush=True)


def closed_loop_child(t0: float, t1: float) -> None:
    """The closed-loop pour, instrumented in [t0, t1]."""
    simulator, _ = closed_loop_pour(fp32=True)
    simulator.AdvanceTo(t0)
    pid = str(os.getpid())
    subprocess.run(["callgrind_control", "-i", "on", pid], capture_output=True, check=False)
    simulator.AdvanceTo(t1)
    subprocess.run(["callgrind_control", "-i", "off", pid], capture_output=True, check=False)


def inclusive_shares(path: Path, total: int) -> dict:
    """Share of `total` in each SHARES function (callgrind_annotate --inclusive)."""
    text = subprocess.run(["callgrind_annotate", "--inclusive=yes", str(path)],
                          capture_output=True, text=True, check=True).stdout
    out = {}
    for key, name in SHARES.items():
        counts = [int(m.group(1).replace(",", "")) for line in text.splitlines()
                  if name in line and (m := re.match(r"\s*([\d,]+)", line))]
        out[key] = round(max(counts, default=0) / max(total, 1), 3)
    return out


def parse_callgrind(path: Path) -> dict:
    """Total instructions and the COUNTED functions' call counts."""
    names, calls, current, total = {}, Counter(), None, 0
    with open(path, errors="replace") as f:
        for line in f:
            m = re.match(r"^(fn|cfn)=\((\d+)\)(?: (.*))?", line)
            if m:
                kind, index, name = m.groups()
                if name:
                    names[index] = name
                if kind == "cfn":
                    current = index
                continue
            m = re.match(r"^calls=(\d+)", line)
            if m and current is not None:
                calls[current] += int(m.group(1))
                continue
            m = re.match(r"^totals: (\d+)", line)
            if m:
                total = int(m.group(1))
    counts = {key: sum(n for i, n in calls.items() if sub in names.get(i, ""))
              for key, sub in COUNTED.items()}
    return {"instructions": total, **counts}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--variants", default="shipped,before,no_almonds",
                        help=f"comma-separated, of {', '.join(VARIANTS)}")
    parser.add_argument("--window", default="1.0,1.5", help="t0,t1 [s] of the instrumented run")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--torques", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    t0, t1 = (float(v) for v in args.window.split(","))
    if args.child:
        child(args.child, args.torques, t0, t1)
        return
    variants = [v for v in args.variants.split(",") if v]
    unknown = sorted(set(variants) - set(VARIANTS))
    if unknown:
        parser.error(f"--variants {unknown!r} not in {VARIANTS!r}")
    if shutil.which("valgrind") is None:
        parser.error("valgrind is not installed (apt-get install valgrind)")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        torques_file = Path(tmp) / "torques.npy"
        np.save(torques_file, record_torques(duration=max(t1, 0.05) + 0.1))
        for variant in variants:
            out = Path(tmp) / f"callgrind.{variant}.out"
            run = subprocess.run(
                ["valgrind", "--tool=callgrind", "--instr-atstart=no",
                 f"--callgrind-out-file={out}", sys.executable, __file__, "--child", variant,
                 "--torques", str(torques_file), "--window", args.window],
                capture_output=True, text=True, check=False)
            if run.returncode != 0:
                errors = [line for line in run.stderr.splitlines() if "Error" in line]
                rows.append({"variant": variant, "failed": errors[-1] if errors else
                             run.stderr.strip().splitlines()[-1]})
                continue
            heights = re.search(r"ALMOND_Z (\[.*\])", run.stdout)
            counts = parse_callgrind(out)
            steps = max(counts["steps"], 1)
            if variant == "closed_loop":
                rows.append({"variant": variant,
                             "instructions_g_per_sim_s": round(
                                 counts["instructions"] / 1e9 / (t1 - t0), 3),
                             "shares": inclusive_shares(out, counts["instructions"])})
                continue
            rows.append({"variant": variant,
                         "instructions_g_per_sim_s": round(counts["instructions"] / 1e9 / (t1 - t0), 3),
                         "plant_steps": counts["steps"],
                         "newton_iterations_per_step": round(counts["newton"] / steps, 2),
                         "line_search_evaluations_per_step": round(counts["line_search"] / steps, 2),
                         "almond_z_at_end": json.loads(heights.group(1)) if heights else None})
    from drake_objattn.provenance import script_made_by

    result = {"benchmark": "plant_instructions", "window_s": [t0, t1], "rows": rows,
              "loadavg": [round(v, 2) for v in os.getloadavg()],
              "made_by": script_made_by(__file__, sys.argv[1:])}
    print(json.dumps(result, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
