#!/usr/bin/env bash
# The main job: set up, then simulate the pouring scene and write what the
# PR2 saw (Meshcat HTML replay + head-camera image) into results/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
mkdir -p results
exec .venv/bin/objattn simulate --scenario_file diagrams/pour.yaml --duration 2 \
  --record results/pour_replay.html --save_image results/pour_head_rgb.png "$@"
