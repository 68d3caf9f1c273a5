rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 60003000001
  files:
  - duration:
      nanoseconds: 60003000001
    message_count: 693
    path: calib4_sqlite3.db3
    starting_time:
      nanoseconds_since_epoch: 1628006967317333312
  message_count: 693
  relative_file_paths:
  - calib4_sqlite3.db3
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1628006967317333312
  storage_identifier: sqlite3
  topics_with_message_count:
  - message_count: 178
    topic_metadata:
      name: /odom
      offered_qos_profiles: []
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  - message_count: 239
    topic_metadata:
      name: /tf
      offered_qos_profiles: []
      serialization_format: cdr
      type: tf2_msgs/msg/TFMessage
      type_description_hash: 
        RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087
  - message_count: 276
    topic_metadata:
      name: /ble_scan
      offered_qos_profiles: []
      serialization_format: cdr
      type: ble_survey_msgs/msg/BleScan
      type_description_hash: 
        RIHS01_2715820b7e29d63bb2295d1098b7a301987d3a80f1fe4ac36778d3be4f5d48c3
  version: 9
