# A valley fold of the unit square along x = 0.5: the right half turns up by 90 degrees.
origami-anim: 1
name: Valley fold
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
  assignments: {"1-4": V}
animation:
  inbetweens: 10
  fps: 30
  interpolation: slerp
correction:
  model: spring-hinge
  solver: explicit
  iterations: 10
  stiffness: 1.0
  damping: 1.0
  dt: 1e-3
  rotation_share: 0.7
  carry: true
effects: []
keyframes:
  - name: flat
    fold_angles: {"1-4": 0}
  - name: folded
    fold_angles: {"1-4": 90}
