# Parameters of the manipulation node graph (robosuite Panda tabletop), shipped models.
# Shared by every node (one home): the environment and the state age.
/**:
  ros__parameters:
    env: robosuite
    # threshold: unset, so the monitor and the filter run at the calibrated operating point
    # in the value model's manifest (python -m salt_ros.evaluation.calibrate). A number
    # here overrides it, and every decision then says the failure bound does not hold.
    state_timeout: 0.5          # s: no approval with an older state; the executor stops
/**/sim_bridge:
  ros__parameters:
    rate_hz: 10.0               # control rate, simulated Hz (dt = 0.1 s)
    real_time_factor: 1.0       # one robosuite step costs about 25 ms: up to about 3x here
    action_timeout: 0.35
    seed: 0                     # first episode (object poses, arm joints); reset takes a seed
    # Where the robot is deployed and the deployment value was trained: objects +-4 cm, arm
    # joints 0.25 rad (manip_offline.yaml's deployment section); "sim": the demonstrations'.
    distribution: deployment
/**/reach_avoid_monitor:
  ros__parameters:
    monitor: salt
    model_dir: ""               # empty: the models shipped in salt_ros/models/manip
    # The deployment value, chosen on validation (test F1 0.835 on 1,000 held-out recorded
    # starts, in its manifest): uncalibrated (docs/manip/calibration_deploy.md), so V <= 0.
    model_file: value_deploy.pt
/**/policy_executor:
  ros__parameters:
    monitor_timeout: 1.0        # s without the monitor's value for the running goal: stop
    # The monitor watching the lift: stop when value_deploy.pt's V of the running goal rises
    # above this (Table II's 'any step' threshold, chosen on the store's validation episodes:
    # docs/manip/table2.json any_step_validation_thresholds.salt; F1 0.918, failure recall
    # 0.837 on the held-out test episodes). Tied to value_deploy.pt: a new value needs its own.
    watch_threshold: 4.1387
    # handover_secret_file: empty = the user's default, $ROS_HOME/salt_ros/handover.secret
    # (made on first use, mode 0600); salt_graph names a fresh one per graph (docs/faults.md)
    model_dir: ""
    model_file: policy.pt
/**/goal_filter:
  ros__parameters:
    world_frame: world          # goal positions must be in this frame (or have an empty one)
    handover_timeout: 1.0       # s the executor has to confirm a goal; later it refuses it
    suggestion_ttl: 30.0
    service_timeout: 1.0
    seed: 0
    similarity:
      measure: euclidean        # between object positions; or sirl / cosine / llm with an intent
/**/scene_markers:               # visualization_msgs/MarkerArray on scene: RViz, Foxglove, bags
  ros__parameters:
    rate_hz: 5.0
    trail_length: 2000
    value_map_size: 0          # points per side of the value map (0: none)
    value_map_period: 2.0
/**/human_interface:
  ros__parameters:
    mode: interactive           # type `object red_mug drinking soup`; answer y / n
