#!/usr/bin/env bash
# The main job: set up, then run the shipped, trained pipeline closed loop
# (head camera -> proposals -> features -> frozen attention -> 4x80 policy ->
# torques -> PR2) on a cluttered table (an apple, a purple cup and random
# clutter) with a mug it never saw (pink), and write the Meshcat replay and
# the attention overlay into results/.
# The policy was trained by `bash scripts/reproduce_policy.sh`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
mkdir -p results
exec .venv/bin/objattn evaluate --policy policies/pour.pt --scenario_file diagrams/pour_clutter.yaml \
  --mugs pink --positions 1 \
  --replay_dir results --overlay results/pour_attention.png --quiet "$@"
