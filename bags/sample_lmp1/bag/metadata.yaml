rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 187500000000
  starting_time:
    nanoseconds_since_epoch: 1780000000000000000
  message_count: 22504
  topics_with_message_count:
  - topic_metadata:
      name: /imu/data
      type: sensor_msgs/msg/Imu
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
    message_count: 9376
  - topic_metadata:
      name: /gps/fix
      type: sensor_msgs/msg/NavSatFix
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_62223ab3fe210a15976021da7afddc9e200dc9ec75231c1b6a557fc598a65404
    message_count: 1876
  - topic_metadata:
      name: /gps/vel
      type: geometry_msgs/msg/TwistWithCovarianceStamped
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_77b67434531e6529b7a0091357b186b6ebdb17fd9ffd3e0c7ce9d3fb11a44563
    message_count: 1876
  - topic_metadata:
      name: /suspension/travel
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
    message_count: 9376
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - bag.mcap
  files:
  - path: bag.mcap
    starting_time:
      nanoseconds_since_epoch: 1780000000000000000
    duration:
      nanoseconds: 187500000000
    message_count: 22504
  custom_data: null
  ros_distro: jazzy
