# The Petal fold (keyframes/petal_fold.yaml) with contact: paper 0.005 thick (1/200 of the sheet).
# It starts from the flat sheet, so the fold itself builds the layer order of the preliminary
# base; every corrected frame is then reached from the one before without any face passing
# through another (continuous collision check on the sheet), layers are held about 0.005 apart
# and no crease folds past 180 degrees. The projection solver closes the hinges between contact's
# pushes, then Newton steps with an IPC barrier close each frame exactly (gap 1e-10) with its sheet
# still free, so faces that share a vertex do not cross near it either (0 crossings of any kind;
# effects/contact_barrier.py). `effects: []` here runs the bare projection solver, bit for bit.
origami-anim: 1
name: Petal fold with contact
pattern:
  vertices: [[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.5, 0], [1, 0.5], [0.5, 1], [0, 0.5], [0.5, 0.20710678118654757], [0.7928932188134524, 0.5], [0.5, 0.7928932188134524], [0.20710678118654757, 0.5]]
  faces: [[0, 5, 9], [0, 9, 12], [0, 12, 8], [9, 4, 12], [5, 1, 9], [9, 1, 4], [1, 10, 4], [1, 6, 10], [2, 7, 11], [2, 11, 10], [2, 10, 6], [11, 4, 10], [7, 3, 11], [11, 3, 4], [3, 12, 4], [3, 8, 12]]
  assignments: {"0-12": M, "0-9": M, "1-4": V, "1-9": M, "3-12": M, "3-4": V, "4-10": M, "4-11": M, "4-12": M, "4-9": M, "5-9": M, "6-10": M, "7-11": M, "8-12": M, "9-12": V}
animation:
  inbetweens: 30
  fps: 30
  interpolation: fold-angles
correction:
  model: spring-hinge
  solver: projection
  iterations: 10
  carry: true
effects:
  - contact: {thickness: 0.005}
keyframes:
  - name: flat sheet
    pose: flat
  - name: preliminary base
    root: 3
    fold_angles: {"1-4": 180, "3-4": 180, "4-10": -180, "4-11": -180, "4-12": -180, "4-9": -180, "5-9": -180, "6-10": -180, "7-11": -180, "8-12": -180}
  - name: flap half lifted
    root: 3
    fold_angles: {"0-12": -41.882040944487684, "0-9": -41.882040944487684, "1-4": 180, "1-9": -41.882040944487684, "3-12": -41.882040944487684, "3-4": 180, "4-10": -180, "4-11": -180, "4-12": -180, "4-9": -180, "5-9": -90, "6-10": -180, "7-11": -180, "8-12": -90, "9-12": 90}
  - name: petal folded
    root: 3
    fold_angles: {"0-12": -180, "0-9": -180, "1-4": 180, "1-9": -180, "3-12": -180, "3-4": 180, "4-10": -180, "4-11": -180, "4-12": -180, "4-9": -180, "5-9": 0, "6-10": -180, "7-11": -180, "8-12": 0, "9-12": 180}
