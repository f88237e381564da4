#!/usr/bin/env bash
# Prints the speed figures into docs/results/speed/ (docs/speed.md reads
# them): where the CPU time of one closed-loop pour goes per simulated second
# (plant step, contact, render, perception, policy, the diagram's overhead),
# the real-time factor of the pour and of the sweep with the shipped policies
# (camera 10 Hz, policy 20 Hz), perception per 320x240 frame with 30 boxes,
# evaluation throughput (`objattn evaluate` of the shipped pour policy, 4 mugs
# x 8 positions, 2 workers, start-up included; its outcomes compared row by
# row with the run before the speed work) and a rollout on a reused diagram. CPU figures are what the
# benchmarks record; the machine's load average sits beside them, since on a
# shared machine the wall time, and less so the CPU time, depend on it.
# The *_before.json files beside them were printed by the same commands at
# the commit before the speed work (their made_by names it).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
P=.venv/bin/python
mkdir -p docs/results/speed
if [ "${SPEED_BEFORE:-0}" = 1 ]; then
  # The *_before.json files of the evaluation and perception benchmarks: these
  # benchmark scripts run against the package of the commit before the speed
  # work (their made_by names it; the throughput benchmark did not exist there).
  $P benchmarks/perception.py --json > docs/results/speed/perception_before.json
  $P benchmarks/evaluate_throughput.py --json > docs/results/speed/evaluate_throughput_before.json
  # and at the commit before the evaluation workers' changes (prestart, mug groups)
  $P benchmarks/evaluate_timeline.py --json > docs/results/speed/evaluate_timeline_before.json
  $P benchmarks/evaluate_throughput.py --json --compare docs/results/speed/evaluate_throughput_before.json > docs/results/speed/evaluate_throughput_workers_before.json
  exit 0
fi
$P benchmarks/closed_loop_profile.py --json --policy policies/pour.pt > docs/results/speed/profile_after.json
$P benchmarks/closed_loop_speed.py --policy policies/pour.pt --rollouts 0 --json > docs/results/speed/closed_loop_speed_pour.json
$P benchmarks/closed_loop_speed.py --policy policies/sweep.pt --scenario_file diagrams/sweep.yaml --rollouts 0 --json > docs/results/speed/closed_loop_speed_sweep.json
$P benchmarks/closed_loop_speed.py --policy policies/pour.pt --rollouts 0 --repeats 5 --json > docs/results/speed/closed_loop_speed_pour_repeats.json
$P benchmarks/closed_loop_speed.py --policy policies/sweep.pt --scenario_file diagrams/sweep.yaml --rollouts 0 --repeats 3 --json > docs/results/speed/closed_loop_speed_sweep_repeats.json
$P benchmarks/perception.py --json > docs/results/speed/perception_after.json
$P benchmarks/perception_levers.py --json --processes 6 > docs/results/speed/perception_levers.json
$P benchmarks/evaluate_throughput.py --json --compare docs/results/speed/evaluate_throughput_before.json > docs/results/speed/evaluate_throughput_after.json
$P benchmarks/evaluate_throughput.py --json --compare docs/results/speed/evaluate_throughput_workers_before.json > docs/results/speed/evaluate_throughput_workers_after.json
$P benchmarks/evaluate_throughput.py --json --compare docs/results/speed/evaluate_throughput_idle.json > docs/results/speed/evaluate_throughput_startup_idle.json
$P benchmarks/evaluate_timeline.py --json > docs/results/speed/evaluate_timeline_after.json
$P benchmarks/outcome_settling.py --json > docs/results/speed/outcome_settling.json
$P benchmarks/rollout_reuse.py --json > docs/results/speed/rollout_reuse.json
# The plant's instructions and contact-solver iterations per variant of the
# contact model, and the closed loop's shares (valgrind's callgrind; ~25 min).
$P benchmarks/plant_instructions.py --json --variants shipped,before,all_wall_supports,stiction_1e-4,almond_stiffness_default,point,similar,sap,near_rigid_2,no_almonds > docs/results/speed/plant_instructions.json
$P benchmarks/plant_instructions.py --json --variants closed_loop --window 0.3,1.3 > docs/results/speed/plant_instructions_closed_loop.json
$P benchmarks/plant_instructions.py --json --variants penetration_5e-3,tamsi > docs/results/speed/plant_instructions_more.json
