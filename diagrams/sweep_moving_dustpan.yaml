# The sweep with the paper's moving target: diagrams/sweep.yaml (the same
# seed, regions and spine, so the same held-out layouts) with the dustpan
# moved once by 5-10 cm, in any direction on the table, starting at a
# random time in the first half of the 5 s episode, over 0.5 s, as a hand
# holding it would (docs/scenarios.md, "The moving dustpan").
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
dustpan_move: {distance: [0.05, 0.10], time: [0.0, 2.5], direction_deg: [-180, 180], duration: 0.5}
