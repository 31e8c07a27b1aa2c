# The paper as published: the P controller (k = 0.0005, 50 px) and open-loop legs timed by
# the platform's speed ("using the knowledge of the robot's current speed and travel
# time", section 4.2), the way home by reversing the trajectory of imagined targets.
markers:
  target: {colour: pink}
  home: {colour: blue}
profile: ardrone2
controller: paper
centre: image_centre         # the paper's drone is the image centre (320, 180), not the principal point
close_legs_on: time
limits:
  mission_time_s: 300
