#!/usr/bin/env bash
# The main job: set up, fetch the meshes nobody here made (robosuite 1.5.2,
# MIT, into the cache, once), then run the shipped, trained pipeline closed
# loop (head camera -> proposals -> features -> frozen attention -> 4x80
# policy -> torques -> PR2) on a table cluttered with those real-product
# meshes, an apple and a purple cup, pouring into a mug it never saw (pink),
# and write the Meshcat replay and the attention overlay into results/.
# The policy was trained by `bash scripts/reproduce_policy.sh` (brown mug,
# plain table only).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/fetch_foreign_objects.sh
mkdir -p results
exec .venv/bin/objattn evaluate --policy policies/pour.pt \
  --scenario_file diagrams/pour_foreign_clutter.yaml --mugs pink --positions 1 \
  --replay_dir results --overlay results/pour_attention.png --quiet "$@"
