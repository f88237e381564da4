#!/usr/bin/env bash
# Reproduces the shipped policies with guided policy search (brown mug, plain
# table, 16 positions, 20 MDGPS iterations) and prints the generalisation
# figures of docs/generalisation.md: success per mug over 16 held-out positions drawn
# uniformly over the region, on the plain table (7 presets), in our clutter,
# among the foreign meshes, and with our mugs loaded as container meshes;
# the no-vision baseline; the GPS wall time (in each train-policy JSON) and
# the local controllers' success. About 30-40 minutes on 2 quiet cores.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/fetch_foreign_objects.sh
O=.venv/bin/objattn
mkdir -p policies results
rm -f policies/pour.pt.gps_state.pt policies/pour_novision.pt.gps_state.pt
$O train-policy --task pour --attention attention/pour_brown.pt --conditions 16 --out policies/pour.pt --plot results/gps_pour.png --quiet --json
$O train-policy --task pour --no_vision --conditions 16 --out policies/pour_novision.pt --plot results/gps_pour_novision.png --quiet --json
.venv/bin/python benchmarks/local_controllers.py --json
$O evaluate --policy policies/pour.pt --mugs brown,pink,white,blue,black_and_white,tall_green,short_red --positions 16 --replay_dir results/eval --workers 2 --plot results/success_pour.png --quiet --json
$O evaluate --policy policies/pour.pt --scenario_file diagrams/pour_clutter.yaml --mugs brown,pink,white --positions 16 --workers 2 --quiet --json
$O evaluate --policy policies/pour.pt --scenario_file diagrams/pour_foreign_clutter.yaml --mugs brown,pink,white --positions 16 --workers 2 --quiet --json
.venv/bin/python benchmarks/mesh_vs_preset_mug.py --policy policies/pour.pt --positions 8 --workers 2
$O evaluate --policy policies/pour_novision.pt --mugs brown --positions 16 --workers 2 --plot results/success_pour_novision.png --quiet --json
