name: paper_centre
description: >
  The paper's first experiment exactly (section 6.1): "though drone takes off from the same
  place in all experiments, due to the unavoidable drift associated with the drone while
  taking off, pixel distance between the center of marker and the position of drone
  changes". The drone takes off from the floor over the pink marker (the launch spot is
  the marker itself), so only the take-off drift moves it off centre.
floor:
  size: [4.0, 3.0]
  texture: carpet
  seed: 13
  resolution: 0.003
places:
  start: {position: [1.5, 1.5], heading_deg: 0}
markers:
  - {name: target, kind: colour, colour: pink, shape: square, size: 0.20, position: [1.5, 1.5]}
distractors:
  - {shape: rect, colour: white, size: [0.297, 0.21], position: [2.6, 2.2], yaw_deg: 15}
cobot:
  start: start
  deck_height: 0.0
  deck_diameter: 0.30
  pad: {colour: pink, size: 0.20}
