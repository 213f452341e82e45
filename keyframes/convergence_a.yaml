# The paper's convergence pattern A (sec. 3.2; it does not print it, we use shared/reference):
# a unit square with one crease x = 0.5 folded to 90 degrees. Interpolated the paper's way
# (centroid and quaternion linearly), the moving face's centre takes the chord and the hinge
# opens mid-way: the correction closes it. The displaced-start experiment of figures 4 and 5
# is `origami-anim experiment convergence`.
origami-anim: 1
name: Convergence pattern A
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
  assignments: {"1-4": V}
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
    fold_angles: {"1-4": 90}
