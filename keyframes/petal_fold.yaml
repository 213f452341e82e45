# The paper's experiment (Furuta, Mitani, Fukui, sec. 4): a Petal fold on a preliminary base.
# Three keyframes: the preliminary base, the front flap half lifted, the petal folded flat.
# Interpolated the paper's way (centroids and quaternions linearly) and corrected frame to frame
# (carry) by the kinematic solver: the spring-hinge model's energy minimised over the fold
# angles, which closes the gaps to rounding and never lets a crease fold through itself.
# petal_fold_paper.yaml is the same fold with the paper's own explicit dynamics.
# Timing: each key is held (half a second, the last one a second) so a viewer sees it; the first
# segment eases in and out, the second leaves the half-lifted flap at full speed and eases into
# the petal. Easing moves the in-betweens along the same path, never off it. (Starting the second
# segment slowly, ease-in or ease-in-out, puts frames within 8 % of the middle key where 10
# kinematic iterations end with layers crossing by up to 3e-4 in 23 to 33 frames.)
# Geometry: shared/reference/test-folds.md. Vertices: 0 c1, 1 c2, 2 c3, 3 c4, 4 C, 5 M1, 6 M2, 7 M3, 8 M4, 9 K1, 10 K2, 11 K3, 12 K4
origami-anim: 1
name: Petal fold
pattern:
  vertices: [[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.5, 0], [1, 0.5], [0.5, 1], [0, 0.5], [0.5, 0.20710678118654757], [0.7928932188134524, 0.5], [0.5, 0.7928932188134524], [0.20710678118654757, 0.5]]
  faces: [[0, 5, 9], [0, 9, 12], [0, 12, 8], [9, 4, 12], [5, 1, 9], [9, 1, 4], [1, 10, 4], [1, 6, 10], [2, 7, 11], [2, 11, 10], [2, 10, 6], [11, 4, 10], [7, 3, 11], [11, 3, 4], [3, 12, 4], [3, 8, 12]]
  assignments: {"0-12": M, "0-9": M, "1-4": V, "1-9": M, "3-12": M, "3-4": V, "4-10": M, "4-11": M, "4-12": M, "4-9": M, "5-9": M, "6-10": M, "7-11": M, "8-12": M, "9-12": V}
animation:
  inbetweens: 60
  fps: 30
  interpolation: linear
  easing: ease-in-out
  hold: 0.5
correction:
  model: spring-hinge
  solver: kinematic
  iterations: 10
  carry: true
effects: []
keyframes:
  - name: preliminary base
    root: 3
    fold_angles: {"1-4": 180, "3-4": 180, "4-10": -180, "4-11": -180, "4-12": -180, "4-9": -180, "5-9": -180, "6-10": -180, "7-11": -180, "8-12": -180}
  - name: flap half lifted
    root: 3
    easing: ease-out
    fold_angles: {"0-12": -41.882040944487684, "0-9": -41.882040944487684, "1-4": 180, "1-9": -41.882040944487684, "3-12": -41.882040944487684, "3-4": 180, "4-10": -180, "4-11": -180, "4-12": -180, "4-9": -180, "5-9": -90, "6-10": -180, "7-11": -180, "8-12": -90, "9-12": 90}
  - name: petal folded
    root: 3
    hold: 1.0
    fold_angles: {"0-12": -180, "0-9": -180, "1-4": 180, "1-9": -180, "3-12": -180, "3-4": 180, "4-10": -180, "4-11": -180, "4-12": -180, "4-9": -180, "5-9": 0, "6-10": -180, "7-11": -180, "8-12": 0, "9-12": 180}
