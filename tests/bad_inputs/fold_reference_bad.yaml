# a scene whose FOLD file has no faces
origami-anim: 1
pattern:
  fold: fold_no_faces.fold
correction:
  dt: 0.01
keyframes:
  - fold_angles: {"1-4": 0}
  - fold_angles: {"1-4": 90}
