# The default mission config: what the marker names in a tree mean, which platform and
# controller fly, and the mission's limits. Replace it with `cosearch run --config FILE`.
markers:
  target: {colour: pink}     # the object searched for
  home: {colour: blue}       # the landing pad on the CoBot
profile: ardrone2
controller: paper            # paper (eq. 1-4 as published) | improved (PID, tuned for the ARDrone)
close_legs_on: odometry      # odometry (visual odometry closes legs and the way home) | time (the paper: speed x travel time)
centre: principal_point      # principal_point (the profile's cx, cy: straight below the camera) | image_centre (the paper's 320, 180)
limits:
  mission_time_s: 300
search:
  coverage_pct: 98           # "not found" only once this share of every area's free floor was seen
  object_size_m: 0.2         # the object searched for: seen means wholly in the frame
