# The traditional bird base: a preliminary base with both flaps petal-folded, on the Petal fold's
# pattern (petal_fold.yaml; shared/reference/test-folds.md), whose mirrored creases (x, y) ->
# (1 - x, 1 - y) are the back flap's petal fold. Written as a book's diagram gives it: collapse the
# preliminary base (every M and V crease flat except the two petals'), then lift both flaps on their
# hinges, K1-K4 (9-12) in front and K2-K3 (10-11) behind, to 90 and to 180. Every other crease is
# solved so each key closes: the kite creases come out at -41.882040944 and -180 on both sides
# (tests/test_driven_keys.py checks them against the petal formulas). See them with
#   origami-anim validate --show-keys keyframes/bird_base_driven.yaml
# Origami Simulator's birdBase.svg draws another bird base, a 3D form with its diagonals at 90,
# kite points at 3/14 and no hinges: `pattern: {svg: birdBase.svg}` with keys `fold: 0.5` and
# `fold: 1` closes on its targets (tests/test_driven_keys.py; the SVG is not in this repository).
# The keys close and no faces cross at them; the corrected in-betweens of the first segment still
# cross (about 60 of 123 frames, depth 0.005: `origami-anim report`): the correction starting both
# flaps off the flat base, not the keys (the one-flap petal_fold_driven.yaml has none).
# Vertices: 0 c1, 1 c2, 2 c3, 3 c4, 4 C, 5 M1, 6 M2, 7 M3, 8 M4, 9 K1, 10 K2, 11 K3, 12 K4
origami-anim: 1
name: Bird base (driven keys)
pattern:
  vertices: [[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.5, 0], [1, 0.5], [0.5, 1], [0, 0.5], [0.5, 0.20710678118654757], [0.7928932188134524, 0.5], [0.5, 0.7928932188134524], [0.20710678118654757, 0.5]]
  faces: [[0, 5, 9], [0, 9, 12], [0, 12, 8], [9, 4, 12], [5, 1, 9], [9, 1, 4], [1, 10, 4], [1, 6, 10], [2, 7, 11], [2, 11, 10], [2, 10, 6], [11, 4, 10], [7, 3, 11], [11, 3, 4], [3, 12, 4], [3, 8, 12]]
  assignments: {"0-12": M, "0-9": M, "1-4": V, "1-9": M, "3-12": M, "3-4": V, "4-10": M, "4-11": M, "4-12": M, "4-9": M, "5-9": M, "6-10": M, "7-11": M, "8-12": M, "9-12": V,
                "2-10": M, "2-11": M, "1-10": M, "3-11": M, "10-11": V}
animation:
  inbetweens: 60
  fps: 30
  interpolation: fold-angles
correction:
  model: spring-hinge
  solver: kinematic
  iterations: 10
  carry: true
effects: []
solve: rest
crease_groups:
  front petal: ["0-9", "0-12", "1-9", "3-12", "9-12"]
  back petal: ["2-10", "2-11", "1-10", "3-11", "10-11"]
keyframes:
  - name: preliminary base
    root: 3
    fold: {amount: 1, except: {front petal: 0, back petal: 0}}
  - name: flaps half lifted
    root: 3
    fold_angles: {"9-12": 90, "10-11": 90}
  - name: bird base
    root: 3
    fold_angles: {"9-12": 180, "10-11": 180}
