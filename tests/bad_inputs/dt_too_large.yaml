# issue 9: a time step of 1e300 (k dt^2 overflows)
origami-anim: 1
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
correction:
  solver: semi-implicit
  dt: 1e300
keyframes:
  - pose: flat
  - fold_angles: {"1-4": 90}
