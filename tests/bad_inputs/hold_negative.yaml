# a key held for a negative time
origami-anim: 1
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
animation:
  fps: 30
keyframes:
  - fold_angles: {"1-4": 0}
  - fold_angles: {"1-4": 90}
    hold: -0.5
