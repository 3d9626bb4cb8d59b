# Offline pipeline of the example task (a plugin): demonstrations -> BC -> value -> Table I.
# python -m salt_ros.pipeline --task point --set paths.models=... (every path can be moved)
paths:
  demos: artifacts/point/demos.npz
  models: artifacts/point/models      # policy.pt, value.pt and their manifest.json
  artifacts: artifacts/point
  report: artifacts/point/report

env:
  name: point2d

expert:                               # salt_point_robot.expert
  demos: 150                          # straight to the goal, only the successful ones
  steps: 100
  gain: 2.0
  seed: 0

bc:
  epochs: 60
  patience: 20
  batch_size: 256
  lr: 2.0e-3
  weight_decay: 0.0
  val_fraction: 0.2
  seed: 0
  network: {hidden: 64, layers: 2, activation: relu}

value:                                # salt_ros.learning.value (the rollout solver)
  chosen: rollout
  seed: 0
  network: {hidden: 128, layers: 3, activation: tanh, value_scale: 1.0, structured: true}
  batch_size: 1000
  optimizer: adamw
  lr: 2.0e-3
  weight_decay: 1.0e-4
  huber_beta: 1.0
  warmup_steps: 200
  sign_weight: 1.0
  sign_temperature: 0.02
  validation: 4000
  eval_every: 500
  rollout:
    trajectories: 8000
    truncate: true
    steps: 2500
    start_fraction: 0.5
    lr_schedule: cosine
    min_lr: 1.0e-5
  rarl:                               # not run here (the pipeline's stages: rollout only)
    trajectories: 1000
    length: 50
    truncate: false
    start_fraction: 0.0
    steps: 1000
    gamma_start: 0.9
    gamma_period: 500
    gamma_max: 0.9999
    lr_schedule: step
    lr_decay: 0.8
    tau: 0.01
    sign_weight: 0.0
    network: {structured: false}

threads: 2

eval:
  grid: [21, 21, 9, 9]                # x, y, g_x, g_y: 35,721 rolled-out points

search:
  samples: 100
  sigma2: 0.1
  max_rounds: 6
  threshold: 0.0

calibration:                          # salt_ros.evaluation.calibrate --task point
  value_file: value.pt
  alpha: 0.01                         # failure rate bound among executed goals
  delta: 0.05                         # 1 - confidence
  split: true                         # approvals and suggestions each at delta / 2
  method: fixed_sequence
  approve_grid: {start: -0.30, stop: 0.05, step: 0.01}
  suggest_grid: {start: -0.30, stop: 0.05, step: 0.02}
  approve_requests: 5000              # uniform (free start, goal) rollouts
  suggest_requests: 1000              # requests rejected at tau_a
  test_requests: 5000
  test_suggest_requests: 500
  seed: 0

ensemble:                             # salt_ros.learning.ensemble: Table II's Ensemble baseline
  members: 5
  bootstrap: false                    # as the paper trains them: same data, seeds 1-5
  seed_base: 1

rewardsum:                            # salt_ros.learning.rewardsum: Table II's RewardSum
  gamma: 0.99
  threshold: 0.05                     # flag when the discounted return is below this
  trajectories: 8000
  steps: 1500
  batch_size: 1000
  lr: 1.0e-3
  seed: 0

table2:                               # salt_ros.evaluation.table2 (the paper's protocol)
  pairs: 1000                         # uniform (free start, goal) pairs per seed
  seeds: 10
  salt_threshold: 0.0
  ensemble:
    epsilon: 0.1                      # the task's ensemble_epsilon (action variance, (m/s)^2)
    sweep: [0.001, 0.003, 0.01, 0.03, 0.1, 0.3]
