# issue 9: the pattern's FOLD file is a device (it said 'FOLD file not found')
origami-anim: 1
pattern: {fold: /dev/null}
keyframes:
  - pose: flat
  - pose: folded
