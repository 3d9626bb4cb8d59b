# Parameters of the navigation node graph (ROS 2 params-file format), shipped models.
# Shared by every node (one home): the environment and the state age.
/**:
  ros__parameters:
    env: dubins
    # threshold: unset, so the monitor and the filter run at the calibrated operating point
    # in the value model's manifest (python -m salt_ros.evaluation.calibrate). A number
    # here overrides it, and every decision then says the failure bound does not hold.
    state_timeout: 0.5          # s: no approval with an older state; the executor stops
/**/sim_bridge:
  ros__parameters:
    rate_hz: 10.0               # control rate, simulated Hz (dt = 0.1 s)
    real_time_factor: 1.0       # simulated s per wall s; tests and demos run faster
    action_timeout: 0.35        # simulated s a command is held before the robot is stopped
    initial_state: [-3.0, 0.0, 1.5707963]
/**/robot_adapter:               # in place of sim_bridge: a robot speaking Odometry / Twist
  ros__parameters:
    odom_frame: world           # odometry in another frame is refused (the run then stops)
    command_timeout: 0.35       # s a command is used before the robot is sent the zero twist
    stop_rate_hz: 20.0          # Hz of the zero twist while the robot must stand still
/**/reach_avoid_monitor:
  ros__parameters:
    monitor: salt
    model_dir: ""               # empty: the models shipped in salt_ros/models/nav
    model_file: value.pt
/**/policy_executor:
  ros__parameters:
    monitor_timeout: 1.0        # s without the monitor's value for the running goal: stop
    # handover_secret_file: empty = the user's default, $ROS_HOME/salt_ros/handover.secret
    # (made on first use, mode 0600); salt_graph names a fresh one per graph (docs/faults.md)
    model_dir: ""
    model_file: policy.pt
/**/goal_filter:
  ros__parameters:
    world_frame: world          # goal positions must be in this frame (or have an empty one)
    handover_timeout: 1.0       # s the executor has to confirm a goal; later it refuses it
    suggestion_ttl: 30.0        # s an ALTERNATIVE awaits the person's answer
    service_timeout: 1.0        # s to wait for the monitor's batch evaluation
    seed: 0
    search:
      samples: 100
      sigma2: 0.1
      max_rounds: 6
      inset: 0.2                # m, as calibrated (params/nav_offline.yaml search.inset)
    similarity:
      measure: euclidean        # continuous goals: euclidean; object goals: also cosine, llm, sirl
/**/scene_markers:               # visualization_msgs/MarkerArray on scene: RViz, Foxglove, bags
  ros__parameters:
    rate_hz: 5.0
    trail_length: 2000
    value_map_size: 31          # points per side of the value map (0: none)
    value_map_period: 2.0
/**/human_interface:
  ros__parameters:
    mode: interactive           # interactive | accept | reject | file
