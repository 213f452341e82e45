# issue 9: a sheet 1e-50 across (ZeroDivisionError in projection before)
origami-anim: 1
pattern:
  vertices: [[0, 0], [0.5e-50, 0], [1e-50, 0], [1e-50, 1e-50], [0.5e-50, 1e-50], [0, 1e-50]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
keyframes:
  - pose: flat
  - fold_angles: {"1-4": 90}
