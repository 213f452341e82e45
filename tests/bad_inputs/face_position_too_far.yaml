# issue 9: a face at [1e9, 1e9, 1e9] (NaN fold angles in the report before)
origami-anim: 1
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
keyframes:
  - pose: flat
  - faces:
      1: {position: [1e9, 1e9, 1e9], quaternion: [0, 0, 0, 1]}
