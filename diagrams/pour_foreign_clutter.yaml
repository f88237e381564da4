# Pouring among meshes nobody here made: pour_clutter.yaml's brown mug target,
# apple and purple cup, with six textured real-product meshes of robosuite
# 1.5.2 (MIT) as the clutter instead of the procedural shapes. Fetch them
# first: `bash scripts/fetch_foreign_objects.sh` (into the cache; a
# cache:foreign/... path resolves there, see drake_objattn/cache_paths.py).
# Scales as in robosuite's own object XMLs (bread 0.8, milk 0.9; the lemon's
# non-uniform (1.5, 1, 1) is left out). Masses: about the real products'.
random_seed: 2
task: pour
held: {kind: bottle, num_almonds: 8}
objects:
  - name: mug
    kind: mug
    variant: brown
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
