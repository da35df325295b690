rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    demonstration: '{"angle_unit": "rad", "attack_height": 0.0035999176535915613,
      "attack_onset": 1.9817057329746648, "behavior": "kick_right_low", "demonstrator_offsets":
      {"Head": [0.0, 8.0, 0.0], "Hips": [0.0, 0.0, 0.0], "LeftArm": [15.0, 0.0, 0.0],
      "LeftFoot": [0.0, -43.0, 0.0], "LeftForeArm": [0.0, -29.0, 0.0], "LeftHand":
      [0.0, -25.0, 0.0], "LeftLeg": [0.0, -44.0, 0.0], "LeftShoulder": [3.0, 22.0,
      0.0], "LeftUpLeg": [9.0, -3.0, 0.0], "Neck": [0.0, 27.0, 0.0], "RightArm": [-15.0,
      0.0, 0.0], "RightFoot": [0.0, -43.0, 0.0], "RightForeArm": [0.0, -29.0, 0.0],
      "RightHand": [0.0, -25.0, 0.0], "RightLeg": [0.0, -44.0, 0.0], "RightShoulder":
      [-3.0, 22.0, 0.0], "RightUpLeg": [-9.0, -3.0, 0.0], "Spine": [0.0, 25.0, 0.0]},
      "demonstrator_topic": "/demonstrator/joint_states", "features": ["angles"],
      "length_unit": "cm", "mapping": "auto", "names": "kinect_v2", "opponent_offsets":
      {"Head": [0.0, 8.0, 0.0], "Hips": [0.0, 0.0, 0.0], "LeftArm": [15.0, 0.0, 0.0],
      "LeftFoot": [0.0, -43.0, 0.0], "LeftForeArm": [0.0, -29.0, 0.0], "LeftHand":
      [0.0, -25.0, 0.0], "LeftLeg": [0.0, -44.0, 0.0], "LeftShoulder": [3.0, 22.0,
      0.0], "LeftUpLeg": [9.0, -3.0, 0.0], "Neck": [0.0, 27.0, 0.0], "RightArm": [-15.0,
      0.0, 0.0], "RightFoot": [0.0, -43.0, 0.0], "RightForeArm": [0.0, -29.0, 0.0],
      "RightHand": [0.0, -25.0, 0.0], "RightLeg": [0.0, -44.0, 0.0], "RightShoulder":
      [-3.0, 22.0, 0.0], "RightUpLeg": [-9.0, -3.0, 0.0], "Spine": [0.0, 25.0, 0.0]},
      "opponent_topic": "/human/joint_states", "rate": 30.000000030000002, "roles":
      {"controlled_agent": "/demonstrator/joint_states", "opponent": "/human/joint_states"},
      "skip_frames": 0, "source_rates": {"demonstrator": 30.000000030000002, "opponent":
      30.000000030000002}, "sources": {"demonstrator": "generated", "opponent": "generated"},
      "task": "martial_arts", "trial": 0}'
  duration:
    nanoseconds: 4966666752
  files:
  - duration:
      nanoseconds: 4966666752
    message_count: 301
    path: kick_right_low_00.mcap
    starting_time:
      nanoseconds_since_epoch: 1750000000000000000
  message_count: 301
  relative_file_paths:
  - kick_right_low_00.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1750000000000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 1
    topic_metadata:
      name: /demonstration/info
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 1
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/String
      type_description_hash: 
        RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
  - message_count: 150
    topic_metadata:
      name: /human/joint_states
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 5
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 150
    topic_metadata:
      name: /demonstrator/joint_states
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 5
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  version: 9
