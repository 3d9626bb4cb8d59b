# Parameters of the navigation node graph (ROS 2 params-file format), shipped models.
/**/sim_bridge:
  ros__parameters:
    env: dubins
    rate_hz: 10.0               # control rate, simulated Hz (dt = 0.1 s)
    real_time_factor: 1.0       # simulated s per wall s; tests and demos run faster
    action_timeout: 0.35        # simulated s a command is held before the robot is stopped
    initial_state: [-3.0, 0.0, 1.5707963]
/**/reach_avoid_monitor:
  ros__parameters:
    env: dubins
    monitor: salt
    model_dir: ""               # empty: the models shipped in salt_ros/models/nav
    model_file: value.pt
    threshold: -0.1             # same as goal_filter search.threshold
    state_timeout: 0.5
/**/policy_executor:
  ros__parameters:
    env: dubins
    model_dir: ""
    model_file: policy.pt
    state_timeout: 0.5          # wall s without state before a safe stop
/**/goal_filter:
  ros__parameters:
    env: dubins
    state_timeout: 0.5          # s: never approve with an older state
    suggestion_ttl: 30.0        # s an ALTERNATIVE awaits the person's answer
    service_timeout: 1.0        # s to wait for the monitor's batch evaluation
    seed: 0
    search:
      samples: 100
      sigma2: 0.1
      max_rounds: 6
      threshold: -0.1           # see docs/nav/report.md, "Suggestions"
    similarity:
      measure: euclidean        # continuous goals: euclidean; object goals: also cosine, llm, sirl
/**/human_interface:
  ros__parameters:
    mode: interactive           # interactive | accept | reject | file
