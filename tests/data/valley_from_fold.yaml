# The valley fold with its pattern in a FOLD file: flat, then the file's own fold angles.
origami-anim: 1
pattern: {fold: valley.fold}
animation: {inbetweens: 5}
correction: {solver: explicit}   # gravity is a force: a dynamics solver
effects:
  - gravity: {acceleration: 9.81}
keyframes:
  - pose: flat
  - pose: folded
    interpolation: fold-angles
  - name: posed
    faces:
      1: {position: [0.5, 0.5, 0.25], axis: [0, 1, 0], angle: -90}
