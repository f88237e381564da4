# Sweeping citrus: like sweep.yaml, but the fruit to sweep is a lemon or a
# lime (drawn per demonstration): the demonstrations that broaden an orange
# attention to citrus.
random_seed: 4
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
