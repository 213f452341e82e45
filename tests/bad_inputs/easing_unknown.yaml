# an easing curve that does not exist, on a key's segment
origami-anim: 1
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
keyframes:
  - fold_angles: {"1-4": 0}
    easing: bounce
  - fold_angles: {"1-4": 90}
