# Parameters of the imu_gps_fusion node
# (ros2 run suspension_analysis imu_gps_fusion --ros-args --params-file config/imu_gps_fusion.yaml).
# Defaults here equal the node's built-in defaults.
# Optional parameters (the "# name: value" lines, one rule for every node): left unset (the line
# commented out, as here, and not given with -p) or set to "", each takes the default named at its end;
# vehicle_file unset is the bundled config/vehicle_lmp1.yaml, and a value the vehicle file holds comes
# from it unless given here. Values shown on those lines are examples (the bundled vehicle's where it has one).
imu_gps_fusion:
  ros__parameters:
    frame_id: map                     # frame of the published pose: local ENU around the datum
    child_frame_id: base_link         # body frame (ISO 8855 / REP-103, x fwd, y left, z up, at the CoG)
    # datum: [47.0, 8.0, 400.0]       # [lat deg, lon deg, ellipsoidal alt m] of the ENU origin; unset = the first valid fix
    # vehicle_file: /path/car.yaml    # vehicle YAML (GPS lever arm and latency); unset = the bundled config/vehicle_lmp1.yaml
    # gps_latency_s: 0.0              # s, fix stamp minus its true measurement time; unset = the vehicle file's sensors.gps_latency_s
    # gps_lever_arm_m: [-0.25, 0.0, 0.68]  # m, [x, y, z] CoG to GPS antenna, body frame; unset = the vehicle file's geometry.gps_lever_arm_m
    # gravity_mps2: 9.806             # m/s^2, gravity magnitude (> 0); unset = WGS84 normal gravity at the datum
    accel_noise_mps2_rthz: 0.08       # m/s^2/sqrt(Hz), white acceleration noise of the Kalman filter (sensor + attitude error)
    accel_bias_walk_mps3_rthz: 0.002  # m/s^3/sqrt(Hz), random walk of the accelerometer bias
    gps_sigma_h_m: 1.0                # m, 1-sigma horizontal fix noise used when the fix has no covariance
    gps_sigma_v_m: 2.0                # m, 1-sigma vertical fix noise used when the fix has no covariance
    vel_type: TwistWithCovarianceStamped  # message type of /gps/vel: TwistWithCovarianceStamped or TwistStamped (geometry_msgs, ENU)
    gps_vel_sigma_mps: 0.1            # m/s, 1-sigma GPS velocity noise per axis used when /gps/vel has no covariance
    gps_slow_error_sigma_h_m: 0.5     # m, steady 1-sigma of the receiver's slowly varying error per horizontal axis (multipath, atmosphere), estimated by the filter (Gauss-Markov states)
    gps_slow_error_sigma_v_m: 1.0     # m, the same vertically
    gps_slow_error_tau_s: 120.0       # s, its correlation time
    gate_chi2: 21.11                  # -, squared Mahalanobis distance above which a fix is rejected (3 dof, 99.99 %)
    max_consecutive_rejections: 20    # -, after this many rejected fixes in a row the next one is accepted (re-convergence)
    history_s: 1.0                    # s, how far back a late (latency) GPS message may rewind the filter
    gravity_gain_radps: 0.3           # 1/s, complementary-filter gain pulling roll/pitch to gravity
    yaw_gain_radps: 0.3               # 1/s, complementary-filter gain pulling yaw to the course over ground
    gyro_sigma_radps: 0.002           # rad/s, 1-sigma body-rate noise written into the odometry twist covariance
    max_outage_s: 5.0                 # s, GPS outage after which /diagnostics reports WARN (coasting on the IMU)
    racing_line_period_s: 1.0         # s, period of /fusion/racing_line
    racing_line_spacing_m: 2.0        # m, minimum spacing of the racing-line points
    racing_line_max_points: 5000      # -, racing-line points kept (oldest dropped): 10 km at 2 m
    diagnostics_period_s: 1.0         # s, period of /diagnostics
    qos_depth: 1000                   # -, queue depth of the reliable data topics
