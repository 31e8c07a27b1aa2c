name: paper
description: >
  The paper's set-up (Konam et al. 2016, section 6): open floor, the drone takes off from
  the CoBot, a pink target 2.0 m straight ahead, the blue landing pad on the CoBot.
floor:
  size: [6.0, 4.0]
  texture: carpet
  seed: 11
  resolution: 0.003
places:
  start: {position: [1.2, 2.0], heading_deg: 0}
markers:
  - {name: target, kind: colour, colour: pink, shape: square, size: 0.20, position: [3.2, 2.0]}
distractors:
  - {shape: rect, colour: white, size: [0.297, 0.21], position: [2.1, 2.9], yaw_deg: 15}
  - {shape: rect, colour: brown, size: [0.45, 0.35], position: [4.4, 1.1], yaw_deg: -10}
  - {shape: disc, colour: grey, size: 0.5, position: [4.6, 3.0]}
  - {shape: rect, colour: dark_red, size: [0.25, 0.18], position: [2.6, 0.9], yaw_deg: 40}
cobot:
  start: start
  speed: 0.75
  deck_height: 0.35
  deck_diameter: 0.55
  pad: {colour: blue, size: 0.30}
