# The paper's sweep distractor test: sweep a lemon or a lime (drawn per
# layout) into the dustpan among the orange cup and the green cup,
# which confused the paper's policy ("the round base of the citrus-colored cups perhaps appear to be idealized fruit"). The scene of
# sweep.yaml (the spine at 0.22 m, the same fruit and dustpan regions); the
# distractors lie on the table beside the push, left of the fruit's and the
# pan's regions (y from 0.10 to 0.30 m), where the camera sees them but the
# brush does not sweep through them. Run with the citrus attention:
#   objattn evaluate --policy policies/sweep.pt --attention attention/sweep_citrus_dustpan.pt \
#     --scenario_file diagrams/eval_sweep_citrus_cups.yaml --redraw_layout --positions 16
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
  - name: orange_cup
    kind: cup
    variant: orange_cup
    role: distractor
    region: {low: [0.55, 0.10, -180], high: [0.85, 0.30, 180]}
  - name: green_cup
    kind: cup
    variant: green_cup
    role: distractor
    region: {low: [0.55, 0.10, -180], high: [0.85, 0.30, 180]}
