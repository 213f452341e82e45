# issue 9: two gravity effects: only the first applied, the report listed both
origami-anim: 1
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
effects:
  - gravity: {acceleration: 1}
  - gravity: {acceleration: 1000}
keyframes:
  - pose: flat
  - fold_angles: {"1-4": 90}
