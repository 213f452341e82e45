# vertices given as a number
origami-anim: 1
pattern:
  vertices: 6
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
correction:
  solver: explicit
keyframes:
  - fold_angles: {"1-4": 0}
  - fold_angles: {"1-4": 90}
