# The Petal fold of petal_fold.yaml written the way a book's diagram gives it: only the creases the
# diagram names. Key 1, the preliminary base: every M and V crease folded flat, except the petal's
# creases (not folded yet). Keys 2 and 3: lift the front flap on the hinge K1-K4 (9-12) to 90, then
# to 180; every other crease is solved so the key closes, continuing from the key before (the four
# kite creases come out at -41.882040944 and -180, K1-M1 and K4-M4 at -90 and 0). Each key resolves
# to petal_fold.yaml's to 1e-6 degrees (timing as there: holds, easing) (tests/test_driven_keys.py); see the solved angles with
#   origami-anim validate --show-keys keyframes/petal_fold_driven.yaml
# Vertices: 0 c1, 1 c2, 2 c3, 3 c4, 4 C, 5 M1, 6 M2, 7 M3, 8 M4, 9 K1, 10 K2, 11 K3, 12 K4
origami-anim: 1
name: Petal fold (driven keys)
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
solve: rest
crease_groups:
  petal: ["0-9", "0-12", "1-9", "3-12", "9-12"]
keyframes:
  - name: preliminary base
    root: 3
    fold: {amount: 1, except: {petal: 0}}
  - name: flap half lifted
    root: 3
    easing: ease-out
    fold_angles: {"9-12": 90}
  - name: petal folded
    root: 3
    hold: 1.0
    fold_angles: {"9-12": 180}
