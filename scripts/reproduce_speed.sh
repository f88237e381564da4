#!/usr/bin/env bash
# Prints the closed loop's speed figures into docs/results/speed/ (docs/speed.md
# reads them): where the CPU time of one closed-loop pour goes per simulated
# second (plant step, contact, render, perception, policy, the diagram's
# overhead), and the real-time factor of the pour and of the sweep with the
# shipped policies (camera 10 Hz, policy 20 Hz). CPU figures are what the
# benchmarks record; the machine's load average sits beside them, since on a
# shared machine the wall time, and less so the CPU time, depend on it.
# The *_before.json files beside them were printed by the same commands at
# the commit before the speed work (their made_by names it).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
P=.venv/bin/python
mkdir -p docs/results/speed
$P benchmarks/closed_loop_profile.py --json --policy policies/pour.pt > docs/results/speed/profile_after.json
$P benchmarks/closed_loop_speed.py --policy policies/pour.pt --rollouts 0 --json > docs/results/speed/closed_loop_speed_pour.json
$P benchmarks/closed_loop_speed.py --policy policies/sweep.pt --scenario_file diagrams/sweep.yaml --rollouts 0 --json > docs/results/speed/closed_loop_speed_sweep.json
# The plant's instructions and contact-solver iterations per variant of the
# contact model, and the closed loop's shares (valgrind's callgrind; ~25 min).
$P benchmarks/plant_instructions.py --json --variants shipped,before,all_wall_supports,stiction_1e-4,almond_stiffness_default,point,similar,sap,near_rigid_2,no_almonds > docs/results/speed/plant_instructions.json
$P benchmarks/plant_instructions.py --json --variants closed_loop --window 0.3,1.3 > docs/results/speed/plant_instructions_closed_loop.json
$P benchmarks/plant_instructions.py --json --variants penetration_5e-3,tamsi > docs/results/speed/plant_instructions_more.json
