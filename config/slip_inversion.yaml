# Parameters of the slip_inversion node (ros2 run ... --ros-args --params-file config/slip_inversion.yaml).
# Defaults here equal the node's built-in defaults.
slip_inversion:
  ros__parameters:
    vehicle_file: ""          # vehicle YAML; "" = the bundled config/vehicle_lmp1.yaml
    tir_front: ""             # MF 6.1 .tir of the front axle; "" = the vehicle file's tyres.tir_file.front
    tir_rear: ""              # MF 6.1 .tir of the rear axle; "" = the vehicle file's tyres.tir_file.rear
    min_batch_interval_s: 0.05 # s, least time between two backlog inversion calls of the worker (tail of a session)
    batch_min_samples: 32     # -, a backlog of at least this many pairs is inverted in one vectorised call
                              #    instead of per sample by the tracker (measured break-even)
    sync_tolerance_s: 0.02    # s, largest stamp difference between corner loads and odometry
    max_wait_s: 1.0           # s (wall time), corner loads wait at most this long for their odometry
    stream_timeout_s: 0.5     # s (wall time), odometry silent this long: loads stop waiting for it
    buffer_length: 2000       # messages kept per input topic (bounded buffers)
    qos_depth: 1000           # -, queue depth of the reliable data topics
    camber_roll_factor: 1.0   # change of ISO camber per rad of body roll (1 = wheels lean with the body)
    min_speed_mps: 2.0        # m/s, below this wheel speed the slip is undefined (NaN)
