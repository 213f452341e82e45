# a pattern FOLD file that does not exist
origami-anim: 1
pattern:
  fold: patterns/no_such_file.fold
correction:
  solver: explicit
keyframes:
  - fold_angles: {"1-4": 0}
  - fold_angles: {"1-4": 90}
