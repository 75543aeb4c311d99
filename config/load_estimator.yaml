# Parameters of the load_estimator node (ros2 run ... --ros-args --params-file config/load_estimator.yaml).
# Defaults here equal the node's built-in defaults.
# Optional parameters (the "# name: value" lines, one rule for every node): left unset (the line
# commented out, as here, and not given with -p) or set to "", each takes the default named at its end;
# vehicle_file unset is the bundled config/vehicle_lmp1.yaml, and a value the vehicle file holds comes
# from it unless given here. Values shown on those lines are examples (the bundled vehicle's where it has one).
load_estimator:
  ros__parameters:
    # vehicle_file: /path/car.yaml # vehicle YAML; unset = the bundled config/vehicle_lmp1.yaml
    frame_id: base_link           # frame_id of the published messages
    imu_rate_hz: 200.0            # Hz, nominal IMU rate (sets the causal filters)
    min_batch_interval_s: 0.0     # s, least time between two model calls (0 = each set as soon as it is complete)
    sync_tolerance_s: 0.02        # s, largest stamp difference between an IMU sample and its odometry
    travel_max_age_s: 0.05        # s, largest stamp difference to a /suspension/travel message
    max_wait_s: 1.0               # s (wall time), an IMU sample waits at most this long for its odometry/travel
    stream_timeout_s: 0.5         # s (wall time), odometry/travel silent this long: samples stop waiting for it
    qos_depth: 1000               # -, queue depth of the reliable data topics
    buffer_length: 2000           # messages kept per input topic (bounded buffers)
    balance_threshold_nm: 250.0   # N*m, yaw moment beyond which the balance is under/oversteer (study)
    yaw_rate_min_rps: 0.05        # rad/s, below this yaw rate the car is on a straight: neutral
    alpha_cutoff_hz: 15.0         # Hz, low-pass of the causal angular-acceleration differentiator
    travel_cutoff_hz: 60.0        # Hz, low-pass of the causal travel rates (damping, unsprung inertia), at most 0.4 x imu_rate_hz
    standstill_speed_mps: 0.3     # m/s, below this speed samples may calibrate the potentiometer offsets
    calibration_samples: 100      # standstill samples whose median reading is taken as static travel
    model_mean_after_s: 2.0       # s, no standstill after this much complete travel: offsets from the running joint fit with the aero coefficients
    # static_damper_travel_m: [0.020, 0.021, 0.025, 0.024]  # m, four damper readings at static load (fl, fr, rl, rr); unset = calibrate at a standstill
