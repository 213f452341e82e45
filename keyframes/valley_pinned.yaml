# Pinning: the hand that holds the paper. The valley fold of valley_90.yaml, folded to 150 degrees
# and interpolated the paper's way (each face's centroid and quaternion linearly), which opens the
# hinge on every in-between (0.17 of the sheet at the middle frame). The right half is held by the
# hand along exactly that interpolated path: `pin` keeps it there bit for bit, and the correction
# moves only the left half, which swings up to meet it (the bare projection solver would share the
# correction between both halves, so neither would follow the written path).
origami-anim: 1
name: Valley fold, right half held
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
  assignments: {"1-4": V}
animation:
  inbetweens: 30
  fps: 30
  interpolation: linear
correction:
  model: spring-hinge
  solver: projection
  iterations: 10
  carry: true
effects:
  - pin: {faces: [1]}
keyframes:
  - name: flat
    pose: flat
  - name: folded
    fold_angles: {"1-4": 150}
