# The simplest fold: a unit square creased at x = 0.5, the right half folded up 90 degrees.
# Interpolated by fold angle, so the hinge stays closed on every frame (gap ~1e-16).
origami-anim: 1
name: Valley fold, 90 degrees
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
  assignments: {"1-4": V}
animation:
  inbetweens: 30
  fps: 30
  interpolation: fold-angles
keyframes:
  - name: flat
    pose: flat
  - name: folded
    fold_angles: {"1-4": 90}
