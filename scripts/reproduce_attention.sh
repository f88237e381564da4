#!/usr/bin/env bash
# Reproduces the shipped attention files and prints their figures (about 30
# minutes on 2 cores, most of it featurizing the pour demonstrations' frames).
# Demonstrations go to demos/.
#
# Pouring: f(o) is the default context-crop feature (square crops of 1.3x
# each box, 224 px, through the whole EfficientNet-Lite0: the pooled 1280-d
# head), and W starts from one example crop of the brown mug, as in the paper
# (Sec. 3.2), before it is trained on 20 brown-mug demonstrations: 10 on a
# plain table and 10 among our own clutter (diagrams/pour_clutter_demos.yaml),
# whose objects are the negatives. Sweeping (orange, dustpan) keeps the
# stride-16 f(o) it was measured with; the citrus attention uses the
# context-crop f(o).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/fetch_foreign_objects.sh
O=.venv/bin/objattn
mkdir -p demos attention results
$O collect-demos --scenario_file diagrams/pour.yaml --num 10 --out demos/pour_brown.hdf5 --quiet --json
$O collect-demos --scenario_file diagrams/pour_clutter_demos.yaml --num 10 --out demos/pour_clutter_demos.hdf5 --quiet --json
$O collect-demos --scenario_file diagrams/pour_distractor.yaml --num 6 --out demos/pour_distractor.hdf5 --quiet --json
$O collect-demos --scenario_file diagrams/sweep_demos.yaml --num 10 --features shared:16 --out demos/sweep.hdf5 --quiet --json
$O collect-demos --scenario_file diagrams/sweep_citrus.yaml --num 6 --features shared:16 --out demos/sweep_citrus.hdf5 --quiet --json
# the citrus attention uses the context-crop f(o): its own sweep demos, and
# citrus demos with the apple and a cup on the table (hard negatives)
$O collect-demos --scenario_file diagrams/sweep_demos.yaml --num 10 --out demos/sweep_ctx.hdf5 --workers 2 --quiet --json
$O collect-demos --scenario_file diagrams/sweep_citrus_distractors.yaml --num 8 --out demos/sweep_citrus_distractors_ctx.hdf5 --workers 2 --quiet --json
# 1. brown mug only (W initialised from the brown mug's crop), on the plain
#    table and among our own clutter (the hard negatives: apple, purple cup,
#    procedural clutter; seed 12, which no evaluation uses), then judged on
#    mugs it never saw: plain table, clutter, the six unseen mugs in clutter,
#    and among the foreign meshes (which no demonstration shows)
$O train-attention --scenario_file diagrams/pour.yaml --init_object mug --demos demos/pour_brown.hdf5 demos/pour_clutter_demos.hdf5 --vectors 1 --names mug --out attention/pour_brown.pt --quiet --json
$O eval-attention --attention attention/pour_brown.pt --scenario_file diagrams/eval_mugs.yaml --episodes 50 --quiet --json
$O eval-attention --attention attention/pour_brown.pt --scenario_file diagrams/pour_clutter.yaml --episodes 50 --quiet --json
$O eval-attention --attention attention/pour_brown.pt --scenario_file diagrams/eval_mugs_clutter.yaml --episodes 50 --quiet --json
$O eval-attention --attention attention/pour_brown.pt --scenario_file diagrams/pour_foreign_clutter.yaml --episodes 50 --quiet --json
$O eval-attention --attention attention/pour_brown.pt --scenario_file diagrams/eval_mugs_foreign_clutter.yaml --episodes 50 --quiet --json
# 2. pink distractor, before and after finetuning on 6 demos that show it
$O eval-attention --attention attention/pour_brown.pt --scenario_file diagrams/pour_distractor.yaml --episodes 50 --quiet --json
$O train-attention --init attention/pour_brown.pt --demos demos/pour_distractor.hdf5 --out attention/pour_brown_distractor.pt --quiet --json
$O eval-attention --attention attention/pour_brown_distractor.pt --scenario_file diagrams/pour_distractor.yaml --episodes 50 --quiet --json
# 4. two vectors (orange, dustpan), initialised from one crop each; the
#    sweep's files keep the paper's plain argmax and colour-only proposals
#    (--objectness_prior 0 --depth_occlusion 0: its
#    policy and hold rule were measured with it)
$O train-attention --scenario_file diagrams/sweep_demos.yaml --init_object orange --init_object dustpan --demos demos/sweep.hdf5 --vectors 2 --names orange,dustpan --objectness_prior 0 --depth_occlusion 0 --out attention/sweep_orange_dustpan.pt --quiet --json
$O eval-attention --attention attention/sweep_orange_dustpan.pt --scenario_file diagrams/sweep.yaml --episodes 50 --quiet --json
# 3. orange attention on lemons/limes (with an apple and a cup about), before and after citrus demos
$O eval-attention --attention attention/sweep_orange_dustpan.pt --scenario_file diagrams/eval_citrus.yaml --episodes 60 --quiet --json
#    The stride-16 orange attention above loses the lime to the apple
#    (lemon 0.94, lime 0.46). With the context-crop f(o) the orange-only
#    attention already takes lemons and limes; finetuning on the citrus demos
#    among decoys gives attention/sweep_citrus_dustpan.pt (the sweep policy
#    keeps attention/sweep_orange_dustpan.pt).
$O train-attention --scenario_file diagrams/sweep_demos.yaml --init_object orange --init_object dustpan --demos demos/sweep_ctx.hdf5 --vectors 2 --names orange,dustpan --objectness_prior 0 --depth_occlusion 0 --out attention/sweep_orange_dustpan_ctx.pt --quiet --json
$O eval-attention --attention attention/sweep_orange_dustpan_ctx.pt --scenario_file diagrams/eval_citrus.yaml --episodes 60 --workers 2 --quiet --json
$O train-attention --init attention/sweep_orange_dustpan_ctx.pt --demos demos/sweep_ctx.hdf5 demos/sweep_citrus_distractors_ctx.hdf5 --vectors 2 --names citrus,dustpan --out attention/sweep_citrus_dustpan.pt --quiet --json
$O eval-attention --attention attention/sweep_citrus_dustpan.pt --scenario_file diagrams/eval_citrus.yaml --targets fruit,dustpan --episodes 60 --workers 2 --quiet --json
