# Sweeping: the PR2 holds a small brush; an orange and a dustpan (its opening
# facing the robot) lie on the table at random spots: the two objects of the
# two-vector attention task.
random_seed: 3
task: sweep
# The spine raised from the default 0.15 m: at 0.15 the arm could not plan a
# cleared sweep (the arm 1 cm off the table) for 7 of the first 48 held-out
# layouts of the demonstrations' regions (an orange near the body, or a push
# from the far left); at 0.22 for none. The head rises with it. The
# demonstrations the attention learned from were recorded at 0.15
# (diagrams/sweep_demos.yaml).
pr2: {torso_lift: 0.22}
held: {kind: sweeper}
# The regions (orange 10 x 32 cm, dustpan 7 x 32 cm) are wider than the
# demonstrations' (8 x 23, 6 x 24): on those a blind push that averages the
# layouts reached the pan a third of the time (the paper's blind policy:
# 11 %). Wider still (orange 12 x 38, dustpan 8 x 38) the arm's IK fails for
# 6 of 32 layouts and the plan teacher sweeps 20/32; here 1 and 25/32
# (docs/sweeping.md, "The regions").
objects:
  - name: orange
    kind: fruit
    variant: orange
    role: target
    region: {low: [0.57, -0.34, -180], high: [0.67, -0.02, 180]}
  - name: dustpan
    kind: dustpan
    role: target
    region: {low: [0.80, -0.28, 160], high: [0.87, 0.04, 200]}
