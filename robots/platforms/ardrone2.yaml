# Parrot AR.Drone 2.0 with its bottom (vertical) camera, as flown in the paper.
# Sources: Parrot AR.Drone SDK 2.0 developer guide; tum_ardrone (Engel et al. 2012)
# for the dynamics; ardrone_autonomy defaults for command ranges.
name: ardrone2
description: Parrot AR.Drone 2.0, bottom camera 640x360 at 30 Hz
camera:
  width: 640
  height: 360
  # ardrone_autonomy's bottom-camera calibration (data/camera_info/ardrone_bottom.yaml,
  # 640x360): the principal point sits 39 px below the frame centre.
  fx: 700.49         # about 49 x 29 deg field of view
  fy: 701.65
  cx: 319.51
  cy: 218.74
  frame_rate: 30.0
  exposure_s: 0.010  # motion blur length = ground speed * exposure
  # The vertical camera is a QVGA (320x240) sensor (Parrot AR.Drone 2.0 technical
  # specifications); the firmware scales it by 2 into the 640x360 stream. The simulator
  # renders at the sensor's resolution and scales the same way.
  sensor_scale: 2
  # The H.264 stream the firmware sends on TCP 5555 (developer guide SDK 2.0, ch. 7:
  # baseline profile, I and P frames, 360p at video:codec_fps = 30). The firmware's rate
  # control adapts between the guide's video:bitrate range of 250-4000 kbit/s; 1500 is an
  # estimate of the indoor rate the paper flew at, not a measurement. Keyframe interval:
  # an estimate (one IDR a second, the period PS-Drone's key-frame-only decoding relies on).
  # libx264 `ultrafast` stands in for the drone's hardware encoder.
  codec:
    profile: baseline
    bitrate_kbps: 1500
    keyframe_interval: 30
    preset: ultrafast
dynamics:
  max_tilt_rad: 0.26         # euler_angle_max; normalised vx/vy are fractions of it
  tilt_tau_s: 0.1            # attitude loop
  velocity_gain_mps: 17.8    # tum_ardrone: v' = drag * (gain * sin(tilt) - v)
  velocity_drag_per_s: 0.58
  max_climb_mps: 0.7         # control:control_vz_max 700 mm/s
  climb_tau_s: 0.3
  max_yaw_rate_rad_s: 1.75   # control:control_yaw 100 deg/s
  hover_tau_s: 0.5          # firmware hover mode (zero command) brakes on optical flow
  yaw_tau_s: 0.2
  takeoff_altitude_m: 1.0    # what the firmware climbs to after AT*REF take-off
  takeoff_climb_mps: 0.5
  landing_descent_mps: 0.35
latency:
  command_delay_s: 0.100
  command_jitter_s: 0.020
  video_delay_s: [0.075, 0.120]
battery:
  flight_time_s: 720.0       # about 12 min on the stock 1000 mAh pack
  idle_drain_pct_per_s: 0.005
  # The dock is simulated as a battery swap over ~45 s (a real 1C charge of the pack takes
  # ~90 min, longer than any simulated mission); not a datasheet figure.
  charge_rate_pct_per_s: 2.0
navdata:
  altitude_sigma_m: 0.01     # ultrasonic
  velocity_sigma_mps: 0.03   # the firmware's optical-flow velocity estimate
  has_velocity: true
drift:
  # Fitted (docs/RESULTS.md, "The drift model"): the paper's task 2 (forward search and
  # hover, 9.40 s mean, sd 0.82 over 20 runs) flown with the paper's protocol and
  # controller; task 3 is the held-out check. Only the magnitudes below were fitted; the
  # structure is the firmware's: hover holds the optical-flow velocity estimate at zero
  # (Bristeau et al. 2011, "The navigation and control technology inside the AR.Drone"),
  # so the disturbance moves the drone only in commanded flight and in hover it drifts by
  # the estimator's error.
  calibrated:
    sigma_mps: [0.005, 0.01]         # fitted: s = 0.01 m/s (sigma in [s/2, s])
    correlation_s: [2.0, 5.0]        # the harsh model's range (one range tried)
    bias_mps: [0.0, 0.0067]          # fitted: [0, 2s/3]
    takeoff_offset_m: [0.02, 0.10]   # set by task 1 (exact mean 0.5 s, the paper 0.7 s)
    episode_probability: 0.0
    episode_speed_mps: [0.20, 0.35]
    episode_duration_s: [1.5, 3.0]
    estimator_sigma_mps: [0.0025, 0.005]  # fitted: [s/4, s/2]
    estimator_correlation_s: [2.0, 5.0]
    hover_holds_estimate: true
  # The drift before calibration, kept for robustness tests: no source, harsher than the
  # paper's own results allow, and the hover does not act against it.
  harsh:
    sigma_mps: [0.02, 0.05]
    correlation_s: [2.0, 5.0]
    bias_mps: [0.01, 0.03]
    takeoff_offset_m: [0.10, 0.30]
    episode_probability: 0.125
    episode_speed_mps: [0.20, 0.35]
    episode_duration_s: [1.5, 3.0]
    estimator_sigma_mps: [0.0, 0.0]
    estimator_correlation_s: [1.0, 1.0]
    hover_holds_estimate: false
# The estimate-noise models (robots/estimation.py): what navdata's attitude, the CoBot's
# pose and the mission's speed model get wrong. A noise level picks one (`estimation:`);
# `exact` (the default) is the simulator's state unaltered. A model's constants never change
# once logs name it: a new model gets a new name and version.
estimation:
  ardrone_v1: &ardrone_v1
    version: 1
    # Roll and pitch. navdata_demo sends theta/phi as floats in millidegrees (SDK 2.0
    # developer guide, navdata_demo_t), so no quantisation to speak of.
    attitude_quantum_rad: 0.0
    # Assumed, not measured: 0.1 deg of white noise per sample. Bristeau et al. 2011
    # describe the estimator (gyro and accelerometer fused, the accelerometer's bias
    # corrected by the vision velocity) but publish no hover noise figure.
    attitude_sigma_rad: 0.00175
    # The level reference is set on the ground by AT*FTRIM (SDK 2.0 guide, "flat trim"),
    # so an off-level deck or the trim's error leaves a per-flight bias. Parrot's 2.0
    # specification gives the accelerometer +-50 mg (2.9 deg) before trim; the residual
    # 0-0.5 deg is assumed.
    attitude_bias_rad: [0.0, 0.0087]
    # Yaw: the firmware integrates its gyro and fuses the magnetometer (ardrone_autonomy's
    # navdata_magneto: heading_gyro_unwrapped, heading_fusion_unwrapped). The gyro's
    # residual bias after the power-on calibration (0-0.1 deg/s) and its random walk
    # (0.03 deg/s per sqrt s) are assumed; they give 1-3 deg over a 20 s flight, the
    # open-loop heading change ardrone_autonomy #142 reports for repeated forward commands.
    gyro_bias_rad_s: [0.0, 0.00175]
    gyro_bias_walk_rad_s: 0.0005
    yaw_sigma_rad: 0.0035           # assumed: 0.2 deg per sample
    # Heading jumps: the magnetometer fusion pulled by indoor fields (ardrone_autonomy #74,
    # a jump at motor start; #76, combined yaw drifting; Paparazzi-devel 2015-01 "AR.Drone 2
    # magnetometer issues", readings 90-180 deg off). Size 1-6 deg: Parrot's 2.0
    # specification gives the magnetometer 6 deg precision; the rate (one a minute) is assumed.
    heading_jump_rate_per_s: 0.0167
    heading_jump_rad: [0.0175, 0.105]
    # The CoBot's localisation: "centimetres and a few degrees" (Biswas & Veloso's CoBot
    # localisation papers, WiFi 2010 and depth-camera CGR 2012, as issue 31 summarises
    # them); the values within that are assumed, not quoted. Per stop: 3 cm and 2 deg;
    # slowly varying: 2 cm and 0.5 deg over 10 s.
    cobot_stop_sigma_m: 0.03
    cobot_stop_sigma_rad: 0.035
    cobot_drift_sigma_m: 0.02
    cobot_drift_sigma_rad: 0.0087
    cobot_drift_correlation_s: 10.0
    # The airframe flown differs from the profile's tum_ardrone-style fit (the mission's
    # SpeedModel) by 5 % (1 sd) on gain and drag. Assumed: no per-unit spread is published;
    # bounded by the paper's task 2 spread (sd 0.82 s of 9.40 s, 8.7 %), which any
    # per-flight speed error would show in.
    speed_gain_sigma: 0.05
    speed_drag_sigma: 0.05
  # ardrone_v1 with the gyro bias where a rate loop puts it: the firmware's yaw loop holds
  # the rate its gyro measures (Bristeau et al. 2011: the attitude loops run on the
  # gyro-integrated estimate), so with no yaw command the airframe truly turns at minus the
  # bias while navdata's yaw holds still, the open-loop heading change of ardrone_autonomy
  # #142. ardrone_v1 put the integrated bias in the report and left the airframe's heading
  # exact, so the paper's law (which reads no yaw) never felt it.
  ardrone_v2: &ardrone_v2
    <<: *ardrone_v1
    version: 2
    yaw_loop_on_gyro: true
  # ardrone_v2 with a bounded heading: v2's random walk, sized for 20 s flights, is
  # unbounded (a median heading error of 61 deg after 300 s, 168 deg after 600 s), where a
  # real firmware fuses its magnetometer (ardrone_autonomy's navdata_magneto publishes
  # heading_gyro_unwrapped and heading_fusion_unwrapped, the fused one what navdata's psi
  # follows). The gyro's bias keeps v1's power-on draw (0-0.1 deg/s) and then wanders as a
  # Gauss-Markov process, the usual MEMS bias-instability model (IEEE Std 952's first-order
  # Markov term), of 0.05 deg/s and 300 s: assumed, sized so a 20 s flight sees what v1 and
  # v2 give it (median 1.3 deg) and an hour's bias stays within the power-on range. The
  # fusion's time constant (20 s) is assumed; the magnetometer's error is Parrot's 6 deg
  # precision (AR.Drone 2.0 specification) taken as 2 sd, slowly varying as the drone
  # moves through the building's field (120 s, assumed). Heading jumps as v1: steps of the
  # estimate, which the fusion now pulls back out over its 20 s. The yaw loop as v2: the airframe
  # still turns at minus the bias, and the report now follows it to within the fusion's
  # error (median 2 deg, p95 under 6 deg however long the flight).
  ardrone_v3:
    <<: *ardrone_v2
    version: 3
    gyro_bias_walk_rad_s: 0.0
    gyro_bias_sigma_rad_s: 0.00087
    gyro_bias_correlation_s: 300.0
    heading_fusion_s: 20.0
    magnetometer_sigma_rad: 0.052
    magnetometer_correlation_s: 120.0
noise:
  none:
    sensor_sigma: 0.0
    motion_blur: false
    exposure_drift: 0.0
    drop_rate: 0.0
    freeze_rate: 0.0
    jpeg_quality: 0
    drift: calibrated
    drift_scale: 0.0
    latency_jitter: false
  nominal:
    sensor_sigma: 4.0          # grey levels, per pixel and channel
    motion_blur: true
    exposure_drift: 0.04       # slow gain random walk, fraction of full scale
    drop_rate: 0.01            # per frame
    freeze_rate: 0.005
    jpeg_quality: 0            # 0 = no compression artefacts
    drift: calibrated
    drift_scale: 1.0
    latency_jitter: true
  harsh:
    sensor_sigma: 9.0
    motion_blur: true
    exposure_drift: 0.10
    drop_rate: 0.05
    freeze_rate: 0.02
    jpeg_quality: 45
    drift: harsh
    drift_scale: 2.0
    latency_jitter: true
  # nominal with the estimate noise (opt-in; `nominal` flies exact estimates)
  real:
    sensor_sigma: 4.0          # grey levels, per pixel and channel
    motion_blur: true
    exposure_drift: 0.04       # slow gain random walk, fraction of full scale
    drop_rate: 0.01            # per frame
    freeze_rate: 0.005
    jpeg_quality: 0            # 0 = no compression artefacts
    drift: calibrated
    drift_scale: 1.0
    latency_jitter: true
    estimation: ardrone_v3
# How the wire data relate to the interface (robots/conventions.py); check them on your
# unit with `cosearch drone check --fly`.
conventions:
  velocity_frame: body          # navdata_demo vx, vy: body frame (ardrone_autonomy publishes them as such)
  velocity_sign: [1, 1]         # vx forward, vy right (SDK 2.0 guide; ardrone_autonomy negates vy for FLU)
  velocity_unit_mps: 0.001      # mm/s (SDK 2.0 guide; ardrone_autonomy and node-ar-drone divide by 1000)
  attitude_sign: [1, 1, 1]      # theta nose-up, phi right-down, psi clockwise (SDK 2.0 guide)
  camera_rotation_deg: 180      # ardrone_autonomy's bottom-camera transform: image-down is forward
