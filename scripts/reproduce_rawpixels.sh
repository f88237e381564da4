#!/usr/bin/env bash
# Reproduces the raw-pixel baseline (Levine et al. 2016) and
# prints its figures: the conv layers pretrained to regress the brown mug's
# position from 2000 rendered head-camera frames (held-out error in mm in the
# JSON), the policy trained by the same MDGPS as ours (16 conditions, 20
# iterations; the conv frozen, its 64 feature points of the first frame held
# in place of nu; GPS wall time in the JSON), and its pour success per mug
# preset at 16 held-out positions, and what the conv layers see of each mug
# (benchmarks/rawpixels_mugs.py). Measured on 2 shared, busy cores:
# pretraining ~15 min (2 epochs), GPS ~12 min, evaluation ~11 min.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
O=.venv/bin/objattn
mkdir -p models/perception policies results
rm -f models/perception/rawpixels_brown.pt.checkpoint policies/pour_rawpixels.pt.gps_state.pt
$O pretrain-rawpixels --out models/perception/rawpixels_brown.pt --epochs 2 --threads 2 --quiet --json
$O train-policy --task pour --rawpixels models/perception/rawpixels_brown.pt --conditions 16 --out policies/pour_rawpixels.pt \
    --plot results/gps_pour_rawpixels.png --workers 2 --quiet --json
$O evaluate --policy policies/pour_rawpixels.pt --mugs brown,pink,white,blue,black_and_white,tall_green,short_red \
    --positions 16 --workers 2 --replay_dir results/eval_rawpixels --plot results/success_pour_rawpixels.png --quiet --json
.venv/bin/python benchmarks/rawpixels_mugs.py --json
