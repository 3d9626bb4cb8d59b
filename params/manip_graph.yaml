# Parameters of the manipulation node graph (robosuite Panda tabletop), shipped models.
/**/sim_bridge:
  ros__parameters:
    env: robosuite
    rate_hz: 10.0               # control rate, simulated Hz (dt = 0.1 s)
    real_time_factor: 1.0       # one robosuite step costs about 25 ms: up to about 3x here
    action_timeout: 0.35
    seed: 0                     # first episode (object poses, arm joints); reset takes a seed
/**/reach_avoid_monitor:
  ros__parameters:
    env: robosuite
    monitor: salt
    model_dir: ""               # empty: the models shipped in salt_ros/models/manip
    model_file: value.pt
    threshold: 0.0
    state_timeout: 0.5
/**/policy_executor:
  ros__parameters:
    env: robosuite
    model_dir: ""
    model_file: policy.pt
    state_timeout: 0.5
/**/goal_filter:
  ros__parameters:
    env: robosuite
    state_timeout: 0.5
    suggestion_ttl: 30.0
    service_timeout: 1.0
    seed: 0
    search:
      threshold: 0.0
    similarity:
      measure: euclidean        # between object positions; or sirl / cosine / llm with an intent
/**/human_interface:
  ros__parameters:
    mode: interactive           # type `object red_mug drinking soup`; answer y / n
