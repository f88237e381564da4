#!/usr/bin/env bash
# Reproduces the shipped sweep policies with guided policy search (orange +
# dustpan; the sweep's recipe tasks/sweep/gps.SWEEP_RECIPE: 40 training
# layouts, 2 samples each, 4 MDGPS iterations, a 4x160 network; the vision
# policy sees the two-vector attention attention/sweep_orange_dustpan.pt)
# and prints the sweep figures of docs/sweeping.md: the scripted expert's own success
# in full contact, the local controllers', the policies' success at 16
# held-out layouts drawn uniformly over both regions (the orange rolling
# under real contact), and what occlusion costs nu and the policy. GPS
# samples the sweep in full contact: the two trainings took 7.2 and 6.2 min
# on 2 cores (26 and 18 min on a slower machine).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
O=.venv/bin/objattn
P=.venv/bin/python
mkdir -p policies results
rm -f policies/sweep.pt.gps_state.pt policies/sweep_novision.pt.gps_state.pt
$P benchmarks/expert_sweep.py --positions 16 --json
$P benchmarks/expert_sweep.py --positions 16 --clear_table --json
$O train-policy --task sweep --attention attention/sweep_orange_dustpan.pt --out policies/sweep.pt --plot results/gps_sweep.png --workers 2 --quiet --json
$O train-policy --task sweep --no_vision --out policies/sweep_novision.pt --plot results/gps_sweep_novision.png --workers 2 --quiet --json
$P benchmarks/local_controllers.py --scenario_file diagrams/sweep.yaml --json
$O evaluate --policy policies/sweep.pt --scenario_file diagrams/sweep.yaml --positions 16 --replay_dir results/eval --workers 2 --quiet --json
$O evaluate --policy policies/sweep_novision.pt --scenario_file diagrams/sweep.yaml --positions 16 --replay_dir none --workers 2 --quiet --json
$P benchmarks/sweep_occlusion.py --positions 8 --thresholds 0.5,0.7,0.8,0.95 --json
$P benchmarks/sweep_occlusion.py --positions 0 --policy policies/sweep.pt --eval_positions 16 --workers 2 --json
