# two vertices at one point: the halves are not joined
origami-anim: 1
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1], [0.5, 0], [0.5, 1]]
  faces: [[0, 1, 4, 5], [6, 2, 3, 7]]
correction:
  solver: explicit
keyframes:
  - fold_angles: {"1-4": 0}
  - fold_angles: {"1-4": 90}
