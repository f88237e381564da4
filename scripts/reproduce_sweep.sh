#!/usr/bin/env bash
# Reproduces the shipped sweep policies with guided policy search (orange +
# dustpan; the sweep's recipe tasks/sweep/gps.SWEEP_RECIPE: 60 training
# layouts, 5 samples each, the searching teacher's nominals, 1 MDGPS iteration,
# a 4x160 network; the vision
# policy sees the two-vector attention attention/sweep_orange_dustpan.pt)
# and prints the sweep figures of docs/sweeping.md: the scripted expert's own success
# in full contact, the local controllers', the policies' success at 16
# held-out layouts drawn uniformly over both regions (the orange rolling
# under real contact), and what occlusion costs nu and the policy. GPS
# samples the sweep in full contact (the trainings' wall times: docs/sweeping.md).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
O=.venv/bin/objattn
P=.venv/bin/python
mkdir -p policies results
rm -f policies/sweep.pt.gps_state.pt policies/sweep_novision.pt.gps_state.pt
$P benchmarks/expert_sweep.py --positions 16 --json
$P benchmarks/expert_sweep.py --positions 16 --clear_table --json
$P benchmarks/expert_sweep.py --clear_table --first_position 500 --positions 64 --json
$P benchmarks/expert_sweep.py --teacher search --split test --positions 64 --json
$P benchmarks/sweep_plan_noise.py --variants plan,oblique15,free,left20 --noise 0.01 --first_position 500 --positions 32 --json
$P benchmarks/sweep_plan_noise.py --variants oblique15_left10,oblique15_left20,oblique15_left30,left30 --noise 0.01 --first_position 500 --positions 32 --json
$P benchmarks/expert_sweep.py --teacher search --variants oblique15,free,oblique50,oblique30,left20,plan,right10,oblique15_left30,left30 --split test --positions 64 --json
$O train-policy --task sweep --attention attention/sweep_orange_dustpan.pt --out policies/sweep.pt --plot results/gps_sweep.png --workers 2 --quiet --json
$O train-policy --task sweep --no_vision --out policies/sweep_novision.pt --plot results/gps_sweep_novision.png --workers 2 --quiet --json
$P benchmarks/local_controllers.py --scenario_file diagrams/sweep.yaml --json
$O evaluate --policy policies/sweep.pt --scenario_file diagrams/sweep.yaml --positions 16 --replay_dir results/eval --workers 2 --quiet --json
$O evaluate --policy policies/sweep_novision.pt --scenario_file diagrams/sweep.yaml --positions 16 --replay_dir none --workers 2 --quiet --json
$P benchmarks/sweep_occlusion.py --positions 8 --thresholds 0.5,0.7,0.8,0.95 --json
$P benchmarks/sweep_occlusion.py --positions 0 --policy policies/sweep.pt --eval_positions 16 --workers 2 --json
# The second training seed, and both policies on the paper table's test split (64 layouts)
$O train-policy --task sweep --attention attention/sweep_orange_dustpan.pt --seed 4 --out results/sweep_seed4.pt --workers 2 --quiet --json
$O evaluate --policy results/sweep_seed4.pt --scenario_file diagrams/sweep.yaml --split test --positions 64 --workers 2 --replay_dir none --quiet --json
$O evaluate --policy policies/sweep.pt --scenario_file diagrams/sweep.yaml --split test --positions 64 --workers 2 --replay_dir none --quiet --json
$O evaluate --policy policies/sweep_novision.pt --scenario_file diagrams/sweep.yaml --split test --positions 64 --workers 2 --replay_dir none --quiet --json
