name: building
description: >
  One floor of an office building: a tiled corridor running east from the CoBot's dock,
  with five search areas off it (rooms of different sizes and floors, doors on both sides)
  and a closet at the far end that is not a search area. The CoBot stops inside each
  room's door facing into the room. The pink target lies in the lab, the third area the
  bundled object_search tree visits.
floor:
  size: [22.0, 11.0]
  texture: tiles
  seed: 11
  resolution: 0.004
  regions:
    - {texture: wood, min: [3.2, 0.6], max: [4.8, 4.4]}       # copy room
    - {texture: carpet, min: [7.4, 5.6], max: [10.2, 9.6]}    # kitchen
    - {texture: carpet, min: [11.8, 5.6], max: [15.6, 10.6]}  # lab
    - {texture: wood, min: [16.4, 0.4], max: [20.0, 4.4]}     # office
    - {texture: carpet, min: [19.0, 5.6], max: [21.2, 8.6]}   # storage
    - {texture: wood, min: [2.0, 5.6], max: [4.0, 8.0]}       # closet (not searched)
places:
  dock: {position: [1.0, 5.0], heading_deg: 0}
  hall_copy: {position: [4.0, 5.0]}
  hall_kitchen: {position: [8.0, 5.0]}
  hall_lab: {position: [12.5, 5.0]}
  hall_office: {position: [17.0, 5.0]}
  hall_storage: {position: [20.5, 5.0]}
  copy_room: {position: [4.0, 4.2], heading_deg: -90}
  kitchen: {position: [8.0, 5.8], heading_deg: 90}
  lab: {position: [12.5, 5.8], heading_deg: 90}
  office: {position: [17.0, 4.2], heading_deg: -90}
  storage: {position: [20.5, 5.8], heading_deg: 90}
corridors:
  - [dock, hall_copy]
  - [hall_copy, hall_kitchen]
  - [hall_kitchen, hall_lab]
  - [hall_lab, hall_office]
  - [hall_office, hall_storage]
  - [hall_copy, copy_room]
  - [hall_kitchen, kitchen]
  - [hall_lab, lab]
  - [hall_office, office]
  - [hall_storage, storage]
# Each area is the room as drawn (its walls), searched from the CoBot's stop at its
# door; the kitchen's counter along the east wall is a keep-out part (the camera sees its
# top, not the floor under it). object_search plans each room's coverage from the camera.
areas:
  - {name: copy_room, min: [3.2, 0.6], max: [4.8, 4.4]}
  - name: kitchen
    min: [7.4, 5.6]
    max: [10.2, 9.6]
    keep_out:
      - {min: [9.6, 7.8], max: [10.2, 9.6]}                    # the counter
  - {name: lab, min: [11.8, 5.6], max: [15.6, 10.6]}
  - {name: office, min: [16.4, 0.4], max: [20.0, 4.4]}
  - {name: storage, min: [19.0, 5.6], max: [21.2, 8.6]}
markers:
  - {name: target, kind: colour, colour: pink, shape: square, size: 0.20, position: [13.4, 8.0]}
distractors:
  - {shape: rect, colour: white, size: [0.297, 0.21], position: [4.1, 2.6], yaw_deg: 15}     # copy paper
  - {shape: rect, colour: grey, size: [0.6, 0.5], position: [3.7, 1.6]}
  - {shape: disc, colour: black, size: 0.8, position: [8.7, 7.2]}                           # chair mat (a navy one passed for the blue pad)
  - {shape: rect, colour: brown, size: [0.5, 0.4], position: [9.4, 8.6], yaw_deg: 10}
  - {shape: rect, colour: red, size: [0.18, 0.18], position: [8.1, 8.0], yaw_deg: 30}       # a red coaster, not pink
  - {shape: rect, colour: beige, size: [0.6, 0.3], position: [12.9, 7.0], yaw_deg: 90}
  - {shape: rect, colour: dark_red, size: [0.24, 0.17], position: [14.6, 9.6], yaw_deg: -30}
  - {shape: rect, colour: orange, size: [0.2, 0.15], position: [17.4, 2.2], yaw_deg: 45}    # an orange folder
  - {shape: rect, colour: white, size: [0.297, 0.21], position: [18.6, 3.1], yaw_deg: -20}
  - {shape: disc, colour: olive, size: 0.5, position: [19.1, 1.5]}
  - {shape: rect, colour: yellow, size: [0.3, 0.2], position: [20.3, 7.1]}                  # a yellow box
  - {shape: rect, colour: black, size: [0.4, 0.4], position: [19.9, 6.4]}
cobot:
  start: dock
  speed: 0.75
  deck_height: 0.35
  deck_diameter: 0.55
  pad: {colour: blue, size: 0.30}
