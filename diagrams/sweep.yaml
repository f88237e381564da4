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
    region: {low: [0.75, -0.30, -180], high: [0.95, -0.05, 180]}
  - name: dustpan
    kind: dustpan
    role: target
    region: {low: [0.80, 0.00, -30], high: [1.00, 0.20, 30]}
