# Attention evaluation in clutter on mugs nobody trained on: pour_clutter.yaml
# (an apple, a purple cup and 4-7 random clutter objects) with the target mug
# drawn from the six presets the attention never saw.
random_seed: 200
task: pour
held: {kind: bottle, num_almonds: 8}
objects:
  - name: mug
    kind: mug
    variant: pink
    variant_choices: [pink, white, blue, black_and_white, tall_green, short_red]
    role: target
    region: {low: [0.58, -0.30, 50], high: [0.75, -0.08, 130]}
  - name: apple
    kind: fruit
    variant: apple
    role: clutter
    region: {low: [0.56, -0.38, -180], high: [0.92, 0.15, 180]}
  - name: purple_cup
    kind: cup
    variant: purple_cup
    role: clutter
    region: {low: [0.56, -0.38, -180], high: [0.92, 0.15, 180]}
clutter:
  count_min: 4
  count_max: 7
  region: {low: [0.55, -0.40, -180], high: [0.95, 0.18, 180]}
