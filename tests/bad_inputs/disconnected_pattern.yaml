# two squares that share no crease
origami-anim: 1
pattern:
  vertices: [[0, 0], [1, 0], [1, 1], [0, 1], [2, 0], [3, 0], [3, 1], [2, 1]]
  faces: [[0, 1, 2, 3], [4, 5, 6, 7]]
keyframes:
  - pose: flat
  - pose: flat
