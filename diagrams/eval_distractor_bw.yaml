# Attention evaluation: the brown target mug with a black-and-white mug as
# the distractor (the paper's second distractor).
random_seed: 300
task: pour
held: {kind: bottle, num_almonds: 8}
objects:
  - name: mug
    kind: mug
    variant: brown
    role: target
    region: {low: [0.58, -0.30, 50], high: [0.75, -0.08, 130]}
  - name: distractor_mug
    kind: mug
    variant: black_and_white
    role: distractor
    region: {low: [0.58, -0.36, 30], high: [0.90, 0.10, 150]}
