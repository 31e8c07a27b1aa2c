name: office
description: >
  A tiled corridor running east with a carpeted office off it to the north. The CoBot
  waits at the dock, drives down the corridor and into the office doorway, facing north;
  the pink target lies 2.0 m ahead of where it stops.
floor:
  size: [14.0, 7.5]
  texture: tiles
  seed: 7
  resolution: 0.004
  regions:
    - {texture: carpet, min: [7.0, 2.4], max: [12.0, 7.5]}
places:
  dock: {position: [1.0, 1.2], heading_deg: 0}
  hall_mid: {position: [5.0, 1.2]}
  office_door: {position: [9.0, 1.2]}
  office: {position: [9.0, 3.4], heading_deg: 90}
  hall_east: {position: [13.0, 1.2]}
corridors:
  - [dock, hall_mid]
  - [hall_mid, office_door]
  - [office_door, office]
  - [office_door, hall_east]
markers:
  - {name: target, kind: colour, colour: pink, shape: square, size: 0.20, position: [9.0, 5.4]}
  - {name: office_tag, kind: apriltag, id: 3, size: 0.16, position: [7.6, 2.9]}
distractors:
  - {shape: rect, colour: white, size: [0.297, 0.21], position: [9.7, 4.6], yaw_deg: 25}
  - {shape: rect, colour: brown, size: [0.5, 0.4], position: [8.1, 5.9], yaw_deg: 5}
  - {shape: disc, colour: navy, size: 0.9, position: [10.6, 6.2]}
  - {shape: rect, colour: beige, size: [0.6, 0.3], position: [11.0, 3.4], yaw_deg: 90}
  - {shape: rect, colour: dark_red, size: [0.24, 0.17], position: [8.3, 4.2], yaw_deg: -30}
  - {shape: rect, colour: grey, size: [1.2, 0.6], position: [3.0, 2.0]}
cobot:
  start: dock
  speed: 0.75
  deck_height: 0.35
  deck_diameter: 0.55
  pad: {colour: blue, size: 0.30}
