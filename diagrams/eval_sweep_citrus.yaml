# Sweeping citrus without distractors: sweep.yaml (the spine at 0.22 m, the
# same regions) with a lemon or a lime (drawn per layout) in the orange's
# place: what the sweep policy does with the citrus attention when nothing
# else is on the table (the control of eval_sweep_citrus_distractors.yaml and
# eval_sweep_citrus_cups.yaml). Run:
#   objattn evaluate --policy policies/sweep.pt --attention attention/sweep_citrus_dustpan.pt \
#     --scenario_file diagrams/eval_sweep_citrus.yaml --positions 16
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
