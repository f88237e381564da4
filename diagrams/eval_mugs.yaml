# Attention evaluation on mugs: the pour scene with the target mug drawn
# from every preset (brown is the training mug; the rest were never seen).
random_seed: 100
task: pour
held: {kind: bottle, num_almonds: 8}
objects:
  - name: mug
    kind: mug
    variant: brown
    variant_choices: [brown, pink, white, blue, black_and_white, tall_green, short_red]
    role: target
    region: {low: [0.58, -0.30, 50], high: [0.75, -0.08, 130]}
