# Sweeping: the PR2 holds a small brush; an orange and a dustpan lie on the
# table at random spots (the two objects of the two-vector attention task).
random_seed: 3
task: sweep
held: {kind: sweeper}
objects:
  - name: orange
    kind: fruit
    variant: orange
    role: target
    region: {low: [0.60, -0.32, -180], high: [0.80, -0.08, 180]}
  - name: dustpan
    kind: dustpan
    role: target
    region: {low: [0.68, 0.00, -30], high: [0.88, 0.15, 30]}
