#!/usr/bin/env bash
# Remakes the shipped region proposer (the meta-attention), models/perception/region_proposer.pt:
# 100 clutter-only worlds x 25 head-camera frames rendered, the RPN head trained 16 epochs
# on frozen EfficientNet-Lite0 features, then its recall on held-out scenes.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
O=.venv/bin/objattn
$O pretrain-proposals --out models/perception/region_proposer.pt --quiet --json
$O eval-proposals --quiet --json
