# a pattern FOLD file that does not exist
origami-anim: 1
pattern:
  fold: patterns/no_such_file.fold
correction:
  dt: 0.01
keyframes:
  - fold_angles: {"1-4": 0}
  - fold_angles: {"1-4": 90}
