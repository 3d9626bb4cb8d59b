# The node graph on the example task: the salt_ros nodes, this package's environment.
# salt_graph --params <this file> (model_dir: the folder the offline pipeline wrote)
/**:
  ros__parameters:
    env: point2d
    state_timeout: 0.5
    # threshold: unset, so the graph runs at the operating point that
    # `python -m salt_ros.evaluation.calibrate --task point` writes into the models' manifest
    # (uncalibrated, V <= 0, and said in every reason, until it has run)
/**/sim_bridge:
  ros__parameters:
    rate_hz: 10.0
    real_time_factor: 1.0
    action_timeout: 0.35
    initial_state: [-2.0, 0.0]
/**/reach_avoid_monitor:
  ros__parameters:
    monitor: salt
    model_dir: artifacts/point/models
    model_file: value.pt
/**/policy_executor:
  ros__parameters:
    monitor_timeout: 1.0
    model_dir: artifacts/point/models
    model_file: policy.pt
/**/goal_filter:
  ros__parameters:
    world_frame: world
    handover_timeout: 1.0
    suggestion_ttl: 30.0
    service_timeout: 1.0
    seed: 0
    search:
      samples: 100
      sigma2: 0.1
      max_rounds: 6
    similarity:
      measure: euclidean
/**/human_interface:
  ros__parameters:
    mode: interactive
