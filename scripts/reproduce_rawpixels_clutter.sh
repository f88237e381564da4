#!/usr/bin/env bash
# Remakes the raw-pixel baseline (Levine et al. 2016) that saw clutter, from
# scratch, and prints its figures. The scene family is the attention
# demonstrations' (diagrams/pour_clutter_demos.yaml, random_seed 12: our own
# procedural clutter, an apple and a purple cup; no foreign mesh, no
# evaluation seed):
# 1. the conv layers pretrained to regress the brown mug's position from 2000
#    head-camera frames in blocks of 10, each block a clutter layout of its
#    own drawn from the seed and the block index, every other block the bare
#    table, 4 epochs (held-out error in mm in the JSON, also on the cluttered
#    and the bare held-out frames apart: summary["clutter"]; the shipped file:
#    32.2, 10.2, 2.71, 2.56 mm after epochs 1-4, 2.58 cluttered, 2.54 bare;
#    the bare-table recipe's 2 epochs would leave it at 10.2 mm);
# 2. the policy by the same MDGPS as the shipped baseline (16 conditions, 20
#    iterations, conv frozen, the first frame's 64 feature points in place of
#    nu), each condition with a clutter layout of its own, the odd ones bare
#    (--redraw_layout);
# 3. its pour success in clutter (a layout per position) and on the plain
#    table, 3 mugs x 8 held-out positions each.
# Single-threaded, one worker, measured on 2 shared cores at a load of ~11:
# rendering 5.2 min, pretraining 4 epochs 5.6 min, GPS 22 min (1324 s),
# each evaluation 3-7 min. The shipped files' figures (printed cells k/n):
# in clutter (a layout per position) brown 5/8, pink 0/8, white 0/8; on the
# plain table brown 7/8, pink 3/8, white 0/8 (the bare-table baseline
# policies/pour_rawpixels.pt: 0/24 in the same clutter; on the same plain
# table brown 8/8, pink 8/8, white 3/8).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
O=.venv/bin/objattn
mkdir -p models/perception policies results
rm -f models/perception/rawpixels_clutter.pt.checkpoint policies/pour_rawpixels_clutter.pt.gps_state.pt
$O pretrain-rawpixels --scenario_file diagrams/pour_clutter_demos.yaml --redraw_clutter_every 10 \
    --out models/perception/rawpixels_clutter.pt --epochs 4 --threads 1 --quiet --json
$O train-policy --task pour --rawpixels models/perception/rawpixels_clutter.pt \
    --scenario_file diagrams/pour_clutter_demos.yaml --conditions 16 --redraw_layout \
    --out policies/pour_rawpixels_clutter.pt --workers 1 --quiet --json
$O evaluate --policy policies/pour_rawpixels_clutter.pt --scenario_file diagrams/pour_clutter.yaml \
    --mugs brown,pink,white --positions 8 --redraw_layout --workers 1 --quiet --json
$O evaluate --policy policies/pour_rawpixels_clutter.pt --mugs brown,pink,white --positions 8 \
    --workers 1 --quiet --json
