# Demonstrations for the attention in clutter (hard negatives): the brown mug
# among our own procedural clutter, an apple and a purple cup, drawn from a
# seed (12) that no evaluation uses. Nothing nobody-here-made appears in it:
# the foreign meshes stay a test.
random_seed: 12
task: pour
held: {kind: bottle, num_almonds: 8}
objects:
  - name: mug
    kind: mug
    variant: brown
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
