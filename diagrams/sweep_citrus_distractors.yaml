# Sweeping citrus among the eval_citrus.yaml decoys: the fruit to sweep is a
# lemon or a lime (drawn per demonstration), with an apple and a cup on the
# table that the arm never goes to: the demonstrations that broaden an orange
# attention to citrus while pushing it off the apple (hard negatives).
random_seed: 6
task: sweep
held: {kind: sweeper}
objects:
  - name: fruit
    kind: fruit
    variant: lemon
    variant_choices: [lemon, lime]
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
