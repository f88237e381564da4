# Attention evaluation among meshes nobody here made, on mugs nobody trained
# on: pour_foreign_clutter.yaml (an apple, a purple cup and six robosuite
# 1.5.2 product meshes; fetch them with `bash scripts/fetch_foreign_objects.sh`)
# with the target mug drawn from the six presets the attention never saw.
random_seed: 300
task: pour
held: {kind: bottle, num_almonds: 8}
objects:
  - name: mug
    kind: mug
    variant: pink
    variant_choices: [pink, white, blue, black_and_white, tall_green, short_red]
    role: target
    region: {low: [0.58, -0.30, 50], high: [0.75, -0.08, 130]}
  - name: apple
    kind: fruit
    variant: apple
    role: clutter
    region: {low: [0.56, -0.38, -180], high: [0.92, 0.15, 180]}
  - name: purple_cup
    kind: cup
    variant: purple_cup
    role: clutter
    region: {low: [0.56, -0.38, -180], high: [0.92, 0.15, 180]}
  - name: cereal
    kind: mesh
    role: clutter
    region: {low: [0.56, -0.38, -180], high: [0.92, 0.15, 180]}
    mesh: {path: "cache:foreign/cereal/cereal.obj", mass: 0.35}
  - name: milk
    kind: mesh
    role: clutter
    region: {low: [0.56, -0.38, -180], high: [0.92, 0.15, 180]}
    mesh: {path: "cache:foreign/milk/milk.obj", scale: 0.9, mass: 0.3}
  - name: can
    kind: mesh
    role: clutter
    region: {low: [0.56, -0.38, -180], high: [0.92, 0.15, 180]}
    mesh: {path: "cache:foreign/can/can.obj", mass: 0.35}
  - name: bottle
    kind: mesh
    role: clutter
    region: {low: [0.56, -0.38, -180], high: [0.92, 0.15, 180]}
    mesh: {path: "cache:foreign/bottle/bottle.obj", mass: 0.3}
  - name: bread
    kind: mesh
    role: clutter
    region: {low: [0.56, -0.38, -180], high: [0.92, 0.15, 180]}
    mesh: {path: "cache:foreign/bread/bread.obj", scale: 0.8, mass: 0.08}
  - name: lemon
    kind: mesh
    role: clutter
    region: {low: [0.56, -0.38, -180], high: [0.92, 0.15, 180]}
    mesh: {path: "cache:foreign/lemon/lemon.obj", mass: 0.1}
