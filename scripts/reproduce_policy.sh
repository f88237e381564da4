#!/usr/bin/env bash
# Reproduces the shipped policies with guided policy search and prints the
# issue-5 figures: success per mug over 8 held-out positions, the no-vision
# baseline, the GPS wall time (in each train-policy JSON) and the
# local controllers' success. About 25 minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
O=.venv/bin/objattn
mkdir -p policies results
rm -f policies/pour.pt.gps_state.pt policies/pour_novision.pt.gps_state.pt
$O train-policy --task pour --attention attention/pour_brown.pt --out policies/pour.pt --plot results/gps_pour.png --quiet --json
$O train-policy --task pour --no_vision --out policies/pour_novision.pt --plot results/gps_pour_novision.png --quiet --json
.venv/bin/python benchmarks/local_controllers.py --json
$O evaluate --policy policies/pour.pt --mugs brown,pink,white,blue,black_and_white,tall_green,short_red --positions 8 --replay_dir results/eval --workers 2 --plot results/success_pour.png --quiet --json
$O evaluate --policy policies/pour_novision.pt --mugs brown --positions 8 --workers 2 --plot results/success_pour_novision.png --quiet --json
