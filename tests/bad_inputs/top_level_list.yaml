# a list instead of a mapping
- origami-anim: 1
- pattern: {}
