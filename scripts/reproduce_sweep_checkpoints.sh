#!/usr/bin/env bash
# The sweep's checkpoint curves (docs/sweeping.md): both sweep
# policies trained for 8 MDGPS iterations with the policy kept after each
# (--keep_iterations), every checkpoint evaluated at held-out layouts 16..31
# (the paper table's 16 are 0..15), and the no-vision checkpoints also at
# 16..47 (the first 4 checkpoints of an 8-iteration run are the files of
# the shipped 4-iteration recipe). About 3.5 hours on 2 cores (GPS about 60 and 30 min, the
# vision checkpoints' evaluations about 5-8 min each).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
O=.venv/bin/objattn
mkdir -p results/checkpoints
$O train-policy --task sweep --attention attention/sweep_orange_dustpan.pt --iterations 8 --keep_iterations --out results/checkpoints/sweep.pt --workers 2 --quiet --json
$O train-policy --task sweep --no_vision --iterations 8 --keep_iterations --out results/checkpoints/sweep_novision.pt --workers 2 --quiet --json
for i in 1 2 3 4 5 6 7 8; do
  $O evaluate --policy results/checkpoints/sweep.it$i.pt --scenario_file diagrams/sweep.yaml --first_position 16 --positions 16 --workers 2 --replay_dir none --quiet --json
  $O evaluate --policy results/checkpoints/sweep_novision.it$i.pt --scenario_file diagrams/sweep.yaml --first_position 16 --positions 32 --workers 2 --replay_dir none --quiet --json
done
