"""A procedural mug as its preset (collision: wall boxes ending in a ring of
cylinders, the rim's rounded lip) and exported as an OBJ loaded with `kind:
mesh, container: true` (collision: its 1 cm columns,
convex_cuts.container_columns; count: the geometric cavity): how
many almonds end up inside each.

    python benchmarks/mesh_vs_preset_mug.py --drops 10          # no robot
    python benchmarks/mesh_vs_preset_mug.py --policy policies/pour.pt --positions 8
    python benchmarks/mesh_vs_preset_mug.py --policy policies/pour.pt --positions 16 --mesh_only

--drops: N random drops of 8 almonds from above each mug (mostly over the
  opening, some over the rim), preset and mesh from the same points.
--policy: `objattn evaluate` (evaluate_policy) on diagrams/pour.yaml with each
  preset, then with the same mug as a mesh target at the same held-out
  positions; rollout by rollout almond counts.
Prints one JSON object.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def mesh_target_scenario(scenario, variant: str):
    """`scenario` with its target mug replaced by the same preset written as
    OBJ (+ MTL, the renderer sees the same mug) and loaded as a container mesh."""
    from drake_objattn.scenario import MeshFile
    from drake_objattn.tasks.pour.conditions import target_container
    from drake_objattn.world import shapes
    from drake_objattn.world.objects import write_object_mesh

    out = copy.deepcopy(scenario)
    target = target_container(out)
    mug = shapes.make_mug(shapes.MUG_PRESETS[variant], name=target.name)
    target.kind, target.variant, target.variant_choices = "mesh", "", []
    target.mesh = MeshFile(path=str(write_object_mesh(mug)), mass=mug.mass, container=True)
    return out


def drops(variants, count: int, seed: int) -> dict:
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.pour.almond_drop import drop_almonds
    from drake_objattn.world import shapes

    base = load_scenario(text="held: {kind: none}\nobjects:\n  - {name: mug, kind: mug, "
                              "variant: brown, role: target, xy_yaw: [0.75, -0.1, 20]}\n")
    rng = np.random.default_rng(seed)
    out = {}
    for variant in variants:
        preset = copy.deepcopy(base)
        preset.objects[0].variant = variant
        mesh = mesh_target_scenario(preset, variant)
        mug = shapes.make_mug(variant)
        rim = float(mug.visual.bounds[1][2])
        rows = []
        for _ in range(count):
            r = mug.params["top_radius"] * np.sqrt(rng.uniform(0, 1.3, size=8))
            a = rng.uniform(0, 2 * np.pi, size=8)
            z = rim + 0.02 + 0.014 * np.arange(8)
            points = np.stack([r * np.cos(a), r * np.sin(a), z], axis=1)
            start = time.perf_counter()
            p = drop_almonds(preset, target="mug", drops_M=points)
            m = drop_almonds(mesh, target="mug", drops_M=points)
            rows.append({"preset": int(p["in_cavity"].sum()), "mesh": int(m["in_cavity"].sum()),
                         "same_almonds": int((p["in_cavity"] == m["in_cavity"]).sum()),
                         "mesh_shift_mm": round(1000 * m["target_shift"], 2),
                         "wall_s": round(time.perf_counter() - start, 2)})
        diff = np.array([r["mesh"] - r["preset"] for r in rows])
        out[variant] = {"preset_mean": float(np.mean([r["preset"] for r in rows])),
                        "mesh_mean": float(np.mean([r["mesh"] for r in rows])),
                        "diff_mean": float(diff.mean()), "abs_diff_max": int(np.abs(diff).max()),
                        "within_one": int((np.abs(diff) <= 1).sum()), "n": len(rows),
                        "rows": rows}
    return out


def policy(variants, policy_path: str, positions: int, workers: int,
           mesh_only: bool = False, split: str = "heldout") -> dict:
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.evaluate_policy import evaluate_policy

    base = load_scenario(filename=ROOT / "diagrams" / "pour.yaml")
    out = {}
    for variant in variants:
        kw = dict(positions=positions, replay_dir=None, progress=False, workers=workers,
                  split=split)
        try:
            mesh = evaluate_policy(policy_path, mesh_target_scenario(base, variant), **kw)
        except RuntimeError as e:  # e.g. the simulation of one rollout went non-finite
            out[variant] = {"error": " ".join(str(e).split())[:300]}
            print(f"mesh_vs_preset_mug: {variant}: {out[variant]['error']}", file=sys.stderr)
            continue
        if mesh_only:
            out[variant] = {"mesh": next(iter(mesh["cells"].values())),
                            "in_mug": [m["in_mug"] for m in mesh["rollouts"]],
                            "failed_jobs": mesh["failed_jobs"]}
            continue
        preset = evaluate_policy(policy_path, base, mugs=[variant], **kw)
        pairs = [(p["in_mug"], m["in_mug"]) for p, m in zip(preset["rollouts"], mesh["rollouts"])]
        out[variant] = {"preset": preset["cells"][variant], "mesh": next(iter(mesh["cells"].values())),
                        "in_mug_pairs": pairs,
                        "within_one": sum(a is not None and b is not None and abs(a - b) <= 1
                                          for a, b in pairs), "n": len(pairs)}
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mugs", default="brown,pink,tall_green", help="comma-separated presets")
    parser.add_argument("--drops", type=int, default=0, help="random drops per mug (no robot)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the drop points")
    parser.add_argument("--policy", default=None, help="a policy file: evaluate both targets")
    parser.add_argument("--positions", type=int, default=8, help="held-out positions per mug")
    parser.add_argument("--workers", type=int, default=1, help="rollout processes")
    parser.add_argument("--split", choices=("heldout", "test"), default="heldout",
                        help="the placements (objattn evaluate --split): test is the paper "
                             "table's")
    parser.add_argument("--mesh_only", action="store_true",
                        help="with --policy: only the mesh targets (the presets are evaluated "
                             "by objattn evaluate)")
    args = parser.parse_args()
    variants = [v for v in args.mugs.split(",") if v]
    if not args.drops and not args.policy:
        parser.error("give --drops N and/or --policy FILE")
    result = {"benchmark": "mesh_vs_preset_mug", "mugs": variants}
    if args.drops:
        result["drops"] = drops(variants, args.drops, args.seed)
    if args.policy:
        result["policy"] = policy(variants, args.policy, args.positions, args.workers,
                                  mesh_only=args.mesh_only, split=args.split)
        result["positions"] = args.positions
        result["split"] = args.split
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
