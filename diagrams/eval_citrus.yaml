# Attention evaluation for sweeping: the fruit to sweep is an orange, a lemon
# or a lime, beside the dustpan, with an apple and a cup as distractors (they
# must not be taken for citrus).
random_seed: 200
task: sweep
held: {kind: sweeper}
objects:
  - name: fruit
    kind: fruit
    variant: orange
    variant_choices: [orange, lemon, lime]
    role: target
    region: {low: [0.58, -0.28, -180], high: [0.66, -0.05, 180]}
  - name: dustpan
    kind: dustpan
    role: target
    region: {low: [0.80, -0.22, 160], high: [0.86, 0.02, 200]}
  - name: apple
    kind: fruit
    variant: apple
    role: distractor
    region: {low: [0.56, -0.40, -180], high: [0.75, 0.12, 180]}
  - name: cup
    kind: cup
    variant: orange_cup
    variant_choices: [orange_cup, green_cup, purple_cup]
    role: distractor
    region: {low: [0.56, -0.40, -180], high: [0.75, 0.12, 180]}
