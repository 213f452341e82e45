# a scene whose FOLD file has no faces
origami-anim: 1
pattern:
  fold: fold_no_faces.fold
correction:
  solver: explicit
keyframes:
  - fold_angles: {"1-4": 0}
  - fold_angles: {"1-4": 90}
