# The paper's convergence pattern B: a unit square with creases x = 0.5 and y = 0.5 (four faces),
# folded 90 degrees along x = 0.5 and 0 along y = 0.5. Rigid faces keep the two halves' quarters
# coplanar; faces that may twist (model: spring-mesh) drift from 90 here.
# Vertices: 0 (0,0), 1 (.5,0), 2 (1,0), 3 (0,.5), 4 (.5,.5), 5 (1,.5), 6 (0,1), 7 (.5,1), 8 (1,1)
origami-anim: 1
name: Convergence pattern B
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [0, 0.5], [0.5, 0.5], [1, 0.5], [0, 1], [0.5, 1], [1, 1]]
  faces: [[0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 7, 6], [4, 5, 8, 7]]
  assignments: {"1-4": V, "4-7": V, "3-4": F, "4-5": F}
animation:
  inbetweens: 60
  fps: 30
  interpolation: linear
correction:
  iterations: 10
keyframes:
  - name: flat
    pose: flat
  - name: folded 90
    fold_angles: {"1-4": 90, "4-7": 90, "3-4": 0, "4-5": 0}
