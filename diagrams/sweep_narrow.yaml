# The sweep on the demonstrations' narrower regions (orange 8 x 23 cm, dustpan
# 6 x 24 cm: diagrams/sweep_demos.yaml's) with sweep.yaml's raised spine: the
# scene the sweep's earlier design studies were measured in (docs/sweeping.md).
# Sweeping: the PR2 holds a small brush; an orange and a dustpan (its opening
# facing the robot) lie on the table at random spots: the two objects of the
# two-vector attention task.
random_seed: 3
task: sweep
# The spine raised from the default 0.15 m: at 0.15 the arm could not plan a
# cleared sweep (the arm 1 cm off the table) for 7 of the first 48 held-out
# layouts (an orange near the body, or a push from the far left); at 0.22 for
# none (and for 2 of the first 40 GPS grid layouts, against 6). The head
# rises with it. The demonstrations the attention learned from were recorded
# at 0.15 (diagrams/sweep_demos.yaml).
pr2: {torso_lift: 0.22}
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
