# Pouring: the PR2 holds a bottle of almonds above the table; the brown
# training mug stands at a random spot of the pouring region.
random_seed: 0
task: pour
simulation_duration: 2.0
held: {kind: bottle, num_almonds: 8}
objects:
  - name: mug
    kind: mug
    variant: brown
    role: target
    region: {low: [0.58, -0.30, 50], high: [0.75, -0.08, 130]}
