# Pouring with a distractor: the brown target mug and the black-and-white mug
# (the paper's second distractor) beside it; same seed as pour_distractor.yaml,
# so the held-out target positions are the same.
random_seed: 1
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
