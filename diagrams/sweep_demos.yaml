# Sweeping: the PR2 holds a small brush; an orange and a dustpan (its opening
# facing the robot) lie on the table at random spots: the two objects of the
# two-vector attention task.
# The scene the sweep demonstrations (and so attention/sweep_orange_dustpan.pt)
# were recorded in: diagrams/sweep.yaml with the PR2's default spine height
# (0.15 m); the sweep policies run at sweep.yaml's 0.22.
random_seed: 3
task: sweep
held: {kind: sweeper}
objects:
  - name: orange
    kind: fruit
    variant: orange
    role: target
    region: {low: [0.58, -0.28, -180], high: [0.66, -0.05, 180]}
  - name: dustpan
    kind: dustpan
    role: target
    region: {low: [0.80, -0.22, 160], high: [0.86, 0.02, 200]}
