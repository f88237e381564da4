# The sweep with the paper's moving target: diagrams/sweep.yaml (the same
# seed, regions and spine, so the same held-out layouts) with the dustpan
# moved once by 5-10 cm, in any direction on the table, starting at a
# random time in the first half of the 5 s episode, over 0.5 s, as a hand
# holding it would (docs/scenarios.md, "The moving dustpan").
random_seed: 3
task: sweep
# The spine and the regions are sweep.yaml's (see there why).
pr2: {torso_lift: 0.22}
held: {kind: sweeper}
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
dustpan_move: {distance: [0.05, 0.10], time: [0.0, 2.5], direction_deg: [-180, 180], duration: 0.5}
