# The paper's sweep distractor test: sweep a lemon or a lime (drawn per
# layout) into the dustpan among an apple, an apricot and the purple cup,
# which the paper's citrus-broadened attention ignored. The scene of
# sweep.yaml (the spine at 0.22 m, the same fruit and dustpan regions); the
# distractors lie on the table beside the push, left of the fruit's and the
# pan's regions (y from 0.10 to 0.30 m), where the camera sees them but the
# brush does not sweep through them. Run with the citrus attention:
#   objattn evaluate --policy policies/sweep.pt --attention attention/sweep_citrus_dustpan.pt \
#     --scenario_file diagrams/eval_sweep_citrus_distractors.yaml --redraw_layout --positions 16
random_seed: 3
task: sweep
pr2: {torso_lift: 0.22}
held: {kind: sweeper}
objects:
  - name: fruit
    kind: fruit
    variant: lemon
    variant_choices: [lemon, lime]
    role: target
    region: {low: [0.57, -0.34, -180], high: [0.67, -0.02, 180]}
  - name: dustpan
    kind: dustpan
    role: target
    region: {low: [0.80, -0.28, 160], high: [0.87, 0.04, 200]}
  - name: apple
    kind: fruit
    variant: apple
    role: distractor
    region: {low: [0.55, 0.10, -180], high: [0.85, 0.30, 180]}
  - name: apricot
    kind: fruit
    variant: apricot
    role: distractor
    region: {low: [0.55, 0.10, -180], high: [0.85, 0.30, 180]}
  - name: cup
    kind: cup
    variant: purple_cup
    role: distractor
    region: {low: [0.55, 0.10, -180], high: [0.85, 0.30, 180]}
