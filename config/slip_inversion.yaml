# Parameters of the slip_inversion node (ros2 run ... --ros-args --params-file config/slip_inversion.yaml).
# Defaults here equal the node's built-in defaults.
# Optional parameters (the "# name: value" lines, one rule for every node): left unset (the line
# commented out, as here, and not given with -p) or set to "", each takes the default named at its end;
# vehicle_file unset is the bundled config/vehicle_lmp1.yaml, and a value the vehicle file holds comes
# from it unless given here. Values shown on those lines are examples (the bundled vehicle's where it has one).
slip_inversion:
  ros__parameters:
    # vehicle_file: /path/car.yaml  # vehicle YAML; unset = the bundled config/vehicle_lmp1.yaml
    # tir_front: /path/front.tir  # MF 6.1 .tir of the front axle; unset = the vehicle file's tyres.tir_file.front
    # tir_rear: /path/rear.tir    # MF 6.1 .tir of the rear axle; unset = the vehicle file's tyres.tir_file.rear
    min_batch_interval_s: 0.05 # s, least time between two backlog inversion calls of the worker (tail of a session)
    batch_min_samples: 32     # -, a backlog of at least this many pairs is inverted in one vectorised call
                              #    instead of per sample by the tracker (measured break-even)
    stream_timeout_s: 0.5     # s (wall time), steering angle silent this long: understeer_angle_rad is NaN
    buffer_length: 2000       # messages kept per input topic (bounded buffers)
    qos_depth: 1000           # -, queue depth of the reliable data topics
    camber_roll_factor: 1.0   # -, change of ISO camber per rad of body roll relative to the road (the corner loads' roll_road_rad; 1 = wheels lean with the body)
    min_speed_mps: 2.0        # m/s, below this wheel speed the slip is undefined (NaN)
    steer_type: Float64       # -, message type of the optional steering angle /vehicle/steering_angle: Float64 (std_msgs) or JointState (sensor_msgs; the vehicle file's steering.joint_name, else position[0])
