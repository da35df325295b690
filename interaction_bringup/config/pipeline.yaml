# Parameters of the pipeline's nodes (pipeline.launch.py loads this file; the values are the
# nodes' defaults). `/**/NODE` matches the node in any namespace (namespace:=/robot1 too).
# Topic names are relative (they resolve in the namespace) and read-only at run time; every
# other parameter takes effect when changed with `ros2 param set` (see each node's --help).
/**/skeleton_ingest:
  ros__parameters:
    input_type: joint_state               # joint_state | azure_kinect | skeleton3d | ros4hri (read-only)
    input_topic: human/joint_states       # sensor_msgs/JointState (Kinect-style skeleton)
    output_topic: interaction/observed    # interaction_msgs/AgentPosture at the model rate
    input_qos: sensor_data                # sensor_data | reliable
    # model: set by the launch file (model:=FILE): its sample_rate is the rate
    rate: 0.0                             # model rate, Hz; 0 = the model file's (10 without one)
    angle_unit: rad                       # rad | deg
    max_gap: 0.5                          # s without a valid frame before NOT_TRACKED
    max_future: 1.0                       # largest accepted stamp lead over now, s
    agent_id: human
    warn_period: 2.0                      # throttle of bad-frame warnings, s
    max_abs_angle: 12.566370614359172     # rad, plausibility limit (read-only; 0 = none)

/**/interaction_inference:
  ros__parameters:
    # model: set by the launch file (model:=FILE)
    algorithm: ""                         # '' | ppca_im | pm_im | hmm_ppca_im: the file must hold it
    behavior: ""                          # '' = automatic selection
    # response: map                       # the loaded algorithm's run-time parameters (PM-IM: response
    #                                     # mean|map|map_interp; hmm_ppca_im: response_smoothing):
    #                                     # declared with the model file's values; set one to override
    input_topic: interaction/observed
    response_topic: interaction/response
    behaviors_topic: interaction/behaviors
    diagnostics_period: 1.0               # s
    max_abs_angle: 12.566370614359172     # rad, plausibility limit of the input (read-only)
    max_abs_position: 5.0                 # m (read-only)
    lookahead: 0.0                        # s, [0, 1]: answer this far ahead (doc/anticipation.md)
    lookahead_mode: fixed                 # fixed | auto (from delay_monitor's budget)
    lookahead_margin: 0.0                 # s, added to the measured delay in auto mode
    lookahead_max: 0.5                    # s, cap of the automatic lookahead
    forecast_horizon: 0.5                 # s, partner forecast (0 = none)
    forecast_topic: interaction/partner_forecast
    delay_topic: interaction/delay_budget

/**/delay_monitor:
  ros__parameters:
    observed_topic: interaction/observed
    response_topic: interaction/response
    command_topic: nao/joint_commands
    state_topic: nao/joint_states
    budget_topic: interaction/delay_budget
    period: 1.0                           # s
    window: 4.0                           # s of commands and states per tracking-lag estimate
    max_lag: 0.6                          # s
    min_motion: 0.02                      # rad
    max_clock_offset: 1.0                 # s

/**/retarget:
  ros__parameters:
    # interface: sim | naoqi (read-only; the launch's robot:= sets it). naoqi adds joint_angles_topic,
    # robot_state_topic, diagnostics_topic, state_timeout, resync_bound, lag_warning,
    # hot_temperature, min_stiffness (doc/real_nao.md)
    interface: sim
    input_topic: interaction/response
    output_topic: nao/joint_commands
    trajectory_topic: nao/joint_trajectory
    markers_topic: nao/retarget_markers
    hand_weight: 1.0
    foot_weight: 1.0
    head_weight: 0.2
    orientation_weight: 0.05
    arm_scale: 0.0                        # 0 = automatic (segment-wise)
    leg_scale: 0.0
    head_scale: 0.0
    max_iterations: 8
    damping: 0.0001
    velocity_scale: 0.5                   # fraction of NAO's joint velocity limits
    acceleration_time: 0.1                # s from rest to the velocity limit (0 = none)
    timeout: 1.0                          # s without responses before going to rest
    rest_rate: 20.0                       # Hz
    publish_trajectory: false
    publish_markers: false
    frame_id: torso
    balance: true                         # balance IK for the free-standing robot (read-only)
    com_margin: 0.02                      # m (read-only)

/**/nao_sim:
  ros__parameters:
    interface: sim                        # sim | naoqi (read-only; robot:=naoqi sim:=true sets naoqi)
    command_topic: nao/joint_commands     # robot:=naoqi: joint_angles (set by the launch file)
    trajectory_topic: nao/joint_trajectory
    state_topic: nao/joint_states         # robot:=naoqi: joint_states (set by the launch file)
    floating: true                        # set by the launch file (floating:=...)
    timestep: 0.002                       # s
    realtime: true
    publish_rate: 50.0                    # Hz
    publish_clock: false
    publish_tf: true
    steps_per_tick: 10
    snapshot_dir: nao_snapshots
    snapshot_width: 640
    snapshot_height: 480
    warn_period: 2.0
    command_interpolation: 0.1            # s ramp to each command (0: step)
    gravity_compensation: true            # read-only
    odom_topic: nao/odom

/**/interaction_markers:
  ros__parameters:
    observed_topic: interaction/observed
    response_topic: interaction/response
    markers_topic: interaction/markers
    frame_id: world
    partner_pose: [1.2, 0.0, 3.141592653589793]   # x, y (m), yaw (rad): facing the robot
    response_pose: [0.0, -0.9, 0.0]
    scale: 1.0
