# All four mugs on the table at once (the paper, Sec. 4.1: "when presented
# with all four mugs, the policy chose to pour into the pink mug"): the brown
# training mug is the target (its held-out positions as in pour.yaml); the
# pink, white and blue mugs stand around it. The paper does not name its
# four evaluation mugs; these are the first four presets. Evaluate with
# --redraw_layout so that the three others move with every position; each
# rollout reports the almonds per mug and which mug received the most.
random_seed: 1
task: pour
held: {kind: bottle, num_almonds: 8}
objects:
  - name: mug
    kind: mug
    variant: brown
    role: target
    region: {low: [0.58, -0.30, 50], high: [0.75, -0.08, 130]}
  - name: pink_mug
    kind: mug
    variant: pink
    role: distractor
    region: {low: [0.58, -0.36, 30], high: [0.90, 0.10, 150]}
  - name: white_mug
    kind: mug
    variant: white
    role: distractor
    region: {low: [0.58, -0.36, 30], high: [0.90, 0.10, 150]}
  - name: blue_mug
    kind: mug
    variant: blue
    role: distractor
    region: {low: [0.58, -0.36, 30], high: [0.90, 0.10, 150]}
