# no pattern section
origami-anim: 1
correction:
  dt: 0.01
keyframes:
  - fold_angles: {"1-4": 0}
  - fold_angles: {"1-4": 90}
