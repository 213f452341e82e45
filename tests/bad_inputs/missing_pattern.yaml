# no pattern section
origami-anim: 1
correction:
  solver: explicit
keyframes:
  - fold_angles: {"1-4": 0}
  - fold_angles: {"1-4": 90}
