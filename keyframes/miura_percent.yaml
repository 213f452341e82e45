# A Miura-ori of 4 x 4 parallelograms (origami_anim.model.generators.miura_ori(4, 4): sides 1, sector
# angle 60 degrees) folded by percentage, as Origami Simulator folds a pattern: `fold: 0.5` starts
# every crease at half its full fold (M -180, V +180) and the key is closed from there. Half of
# every target does not close (the straight creases fold less than the zigzag ones on the rigid
# motion, tan(rho_s / 2) = cos(60) tan(rho_z / 2)), so the key is solved onto the rigid motion:
# zigzag creases 99.309, straight ones 60.965 degrees (tests/test_driven_keys.py checks it against
# generators.miura_fold_angles). Three lines animate the whole pattern; see them resolved with
#   origami-anim validate --show-keys keyframes/miura_percent.yaml
origami-anim: 1
name: Miura-ori by percentage
pattern:
  vertices: [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [4.0, 0.0], [0.5, 0.866025403784439], [1.5, 0.866025403784439], [2.5, 0.866025403784439], [3.5, 0.866025403784439], [4.5, 0.866025403784439], [0.0, 1.732050807568877], [1.0, 1.732050807568877], [2.0, 1.732050807568877], [3.0, 1.732050807568877], [4.0, 1.732050807568877], [0.5, 2.598076211353316], [1.5, 2.598076211353316], [2.5, 2.598076211353316], [3.5, 2.598076211353316], [4.5, 2.598076211353316], [0.0, 3.464101615137754], [1.0, 3.464101615137754], [2.0, 3.464101615137754], [3.0, 3.464101615137754], [4.0, 3.464101615137754]]
  faces: [[0, 1, 6, 5], [1, 2, 7, 6], [2, 3, 8, 7], [3, 4, 9, 8], [5, 6, 11, 10], [6, 7, 12, 11], [7, 8, 13, 12], [8, 9, 14, 13], [10, 11, 16, 15], [11, 12, 17, 16], [12, 13, 18, 17], [13, 14, 19, 18], [15, 16, 21, 20], [16, 17, 22, 21], [17, 18, 23, 22], [18, 19, 24, 23]]
  assignments: {"1-6": M, "2-7": V, "3-8": M, "5-6": V, "6-7": M, "6-11": M, "7-8": V, "7-12": V, "8-9": M, "8-13": M, "10-11": M, "11-12": V, "11-16": M, "12-13": M, "12-17": V, "13-14": V, "13-18": M, "15-16": V, "16-17": M, "16-21": M, "17-18": V, "17-22": V, "18-19": M, "18-23": M}
animation:
  inbetweens: 40
  fps: 30
  interpolation: fold-angles
correction:
  model: spring-hinge
  solver: kinematic
  iterations: 10
keyframes:
  - {name: flat, fold: 0, root: 5}
  - {name: half folded, fold: 0.5, root: 5}
  - {name: folded flat, fold: 1, root: 5}
