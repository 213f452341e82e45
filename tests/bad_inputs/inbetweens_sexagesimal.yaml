# issue 9: `1:00` is 60 in YAML 1.1; in YAML 1.2 it is text, not a number
origami-anim: 1
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
animation:
  inbetweens: 1:00
keyframes:
  - pose: flat
  - fold_angles: {"1-4": 90}
