# issue 9: damping 1e308
origami-anim: 1
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
correction:
  solver: semi-implicit
  damping: 1e308
keyframes:
  - pose: flat
  - fold_angles: {"1-4": 90}
