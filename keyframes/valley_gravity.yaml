# Gravity, in units of the sheet: the valley fold of valley_90.yaml with its left half held by the
# hand (pin) while the right half folds up to 90 degrees. `sag: 0.05` is the gap gravity would open,
# at rest, at the hinge of the face its springs hold least well (a share of the sheet's size: 0.05
# of the 1.41 diagonal); here the flap also swings down about its hinge as it rises, by what each
# frame's 20 semi-implicit steps of 0.03 s integrate: it trails up to 0.13 below its written path,
# with the hinge open by up to 0.039. Gravity's pull fades out toward each key as the carried
# correction does (a frame feels its carry weight of it, a key none), so both keys are met as
# written. The raw frames are closed (interpolated by fold angle), so the report says in one line
# that the effect left the gap worse than raw on the 30 frames between the keys: gravity's work.
origami-anim: 1
name: Valley fold under gravity, left half held
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
  assignments: {"1-4": V}
animation:
  inbetweens: 30
  fps: 30
  interpolation: fold-angles
correction:
  model: spring-hinge
  solver: semi-implicit
  iterations: 20
  dt: 0.03
  carry: true
effects:
  - gravity: {sag: 0.05, direction: [0, 0, -1]}
  - pin: {faces: [0]}
keyframes:
  - name: flat
    pose: flat
  - name: folded
    fold_angles: {"1-4": 90}
