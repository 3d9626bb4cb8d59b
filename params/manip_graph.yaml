# Parameters of the manipulation node graph (robosuite Panda tabletop), shipped models.
# Shared by every node (one home): the environment, the safety threshold and the state age.
/**:
  ros__parameters:
    env: robosuite
    threshold: 0.0              # V <= threshold is safe (monitor and filter)
    state_timeout: 0.5          # s: no approval with an older state; the executor stops
/**/sim_bridge:
  ros__parameters:
    rate_hz: 10.0               # control rate, simulated Hz (dt = 0.1 s)
    real_time_factor: 1.0       # one robosuite step costs about 25 ms: up to about 3x here
    action_timeout: 0.35
    seed: 0                     # first episode (object poses, arm joints); reset takes a seed
/**/reach_avoid_monitor:
  ros__parameters:
    monitor: salt
    model_dir: ""               # empty: the models shipped in salt_ros/models/manip
    model_file: value.pt
/**/policy_executor:
  ros__parameters:
    model_dir: ""
    model_file: policy.pt
/**/goal_filter:
  ros__parameters:
    suggestion_ttl: 30.0
    service_timeout: 1.0
    seed: 0
    similarity:
      measure: euclidean        # between object positions; or sirl / cosine / llm with an intent
/**/human_interface:
  ros__parameters:
    mode: interactive           # type `object red_mug drinking soup`; answer y / n
