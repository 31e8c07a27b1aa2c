name: centre
description: >
  The paper's first experiment (section 6.1): the drone takes off from the floor (a flat
  launch mat with the blue pad) and the pink target is already in view, a little ahead
  and to the side; take-off drift changes where it appears.
floor:
  size: [4.0, 3.0]
  texture: carpet
  seed: 13
  resolution: 0.003
places:
  start: {position: [1.5, 1.5], heading_deg: 0}
markers:
  - {name: target, kind: colour, colour: pink, shape: square, size: 0.15, position: [1.60, 1.16]}
distractors:
  - {shape: rect, colour: white, size: [0.297, 0.21], position: [2.6, 2.2], yaw_deg: 15}
cobot:
  start: start
  deck_height: 0.0
  deck_diameter: 0.45
  pad: {colour: blue, size: 0.25}
