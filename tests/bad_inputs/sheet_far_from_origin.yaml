# issue 9: a unit sheet 1e8 from the origin: rounding opens its creases
origami-anim: 1
pattern:
  vertices: [[1e8, 0], [1.000000005e8, 0], [1.00000001e8, 0], [1.00000001e8, 1], [1.000000005e8, 1], [1e8, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
keyframes:
  - pose: flat
  - fold_angles: {"1-4": 90}
