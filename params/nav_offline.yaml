# Offline SALT pipeline for the navigation task (Dubins car through a narrow passage).
# Every stage reads its section; override any key with --set section.key=value.
paths:
  demos: salt_ros/models/nav/demos.npz      # shipped: the Fig. 3 picture draws them
  models: salt_ros/models/nav               # policy.pt, value.pt, value_rarl.pt, manifest.json
  artifacts: artifacts/nav                  # not shipped: ground-truth grid, training logs
  report: docs/nav

env:
  name: dubins

expert:
  grid: [101, 101, 72]        # x, y nodes over [-5, 5] (0.1 m), phi cells over [0, 2 pi) (5 deg)
  n_omegas: 9                 # turn rates in [-2, 2] rad/s
  macro_steps: 3              # hold the turn rate 0.3 s per grid update
  safety_margin: 0.1          # m of extra wall clearance the expert keeps
  max_iterations: 200
  tolerance: 1.0e-5
  train_goals: [-3.0, 0.0, 3.0]
  demos_per_goal: 50
  start_clearance: 0.2        # m from any wall for demonstration starts
  seed: 0

bc:
  epochs: 500
  patience: 100
  batch_size: 256
  lr: 1.0e-3
  weight_decay: 0.0
  val_fraction: 0.2
  seed: 0
  network: {hidden: 128, layers: 3, activation: relu}

value:                        # salt_ros.learning.value.ValueConfig (rollout: / rarl: override)
  chosen: rollout             # exported as value.pt; the other solver's net is value_<solver>.pt
  seed: 0
  # value_scale: SymLog scale (m^2); structured: project onto h <= V <= max(l, h) (ValueNet)
  network: {hidden: 512, layers: 3, activation: tanh, value_scale: 1.0, structured: true}
  batch_size: 1000
  optimizer: adamw
  lr: 1.0e-3
  weight_decay: 1.0e-4
  huber_beta: 1.0
  warmup_steps: 1000          # fit max(l, h) on uniform samples first (both solvers)
  sign_weight: 1.0            # logistic term on the label's sign, temperature below
  sign_temperature: 0.02
  validation: 20000           # held-out uniform (s, g) with rollout truth, for the curves
  eval_every: 1000
  rollout:
    trajectories: 50000       # uniform (s, g) rolled out 400 steps, kept up to the outcome
    truncate: true
    steps: 40000
    # plus 100,000 rollouts from the (s, g) of 1,000,000 uniform ones where value_uniform.pt
    # is unsure (|V| < 0.1): exact labels near the zero level (docs/nav/README.md)
    focus_model: value_uniform.pt
    focus_pool: 1000000
    focus_band: 0.1
    focus_trajectories: 100000
    start_fraction: 0.5       # share of each batch drawn from the start states
    lr_schedule: cosine
    min_lr: 1.0e-5
  uniform:                    # `--uniform`: value_uniform.pt, the rollout solver on uniform data
    steps: 20000              # (the value.pt of 2026-12-18, which the focus draws from)
    focus_trajectories: 0
  rarl:
    trajectories: 10000       # the replay buffer: 10,000 policy rollouts of 50 steps,
    length: 50                # 500,000 transitions, every state kept
    truncate: false
    start_fraction: 0.0       # draw transitions only
    steps: 60000              # the paper's schedule scaled 4x down: see docs/nav/README.md
    gamma_start: 0.9
    gamma_period: 5000        # gamma = 1 - 0.1 * 0.5^k, k = step // period, <= 0.9999
    gamma_max: 0.9999
    lr_schedule: step
    lr_decay: 0.8             # learning rate x0.8 every period
    tau: 0.01                 # soft target update
    # Faithful to the paper: plain Huber regression, no sign term, no bound projection.
    sign_weight: 0.0
    network: {structured: false}

threads: 2

eval:
  grid: [50, 50, 20, 20]      # x, y, phi, g_y: the paper's dense grid, 1,000,000 points

search:                       # continuous goal search (the paper: 100 samples, sigma^2 = 0.1)
  samples: 100
  sigma2: 0.1                 # m^2, doubled after a round with no feasible sample
  max_rounds: 6
  threshold: -0.1             # suggest/approve only V <= threshold: see docs/nav/report.md
  inset: 0.2                  # m: propose a goal this far inside the safe set (docs/calibration.md)

ensemble:                     # salt_ros.learning.ensemble: the Table II Ensemble baseline
  members: 5                  # the paper's M
  bootstrap: true             # each member on a resample of the demonstration trajectories
  seed_base: 1                # member k trains with seed seed_base + k - 1 (the policy: 0)

table2:                       # salt_ros.evaluation.table2 (the paper's protocol)
  pairs: 1000                 # uniform (free start, goal) pairs per seed
  seeds: 10
  salt_threshold: 0.0         # SALT flags V > this
  ensemble:                   # members: those of the ensemble section above
    epsilon: 2.5              # the paper's navigation epsilon (action variance, (rad/s)^2)
    sweep: [0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0, 2.5]

rewardsum:                    # salt_ros.learning.rewardsum: the Table II RewardSum baseline
  gamma: 0.99                 # discount of the sparse reward (+1 target, -1 failure, 0 else)
  threshold: 0.05             # flag when V < this (about 0.99^300: success within 300 steps)
  trajectories: 20000         # uniform free (start, goal) rollouts, exact returns
  steps: 5000
  batch_size: 1000
  lr: 1.0e-3
  seed: 0

calibration:                  # salt_ros.evaluation.calibrate (issue 13): see docs/nav/calibration.md
  value_file: value.pt
  alpha: 0.01                 # failure rate bound among executed goals
  delta: 0.05                 # 1 - confidence
  split: true                 # delta is the joint level: each point at delta / 2
  method: fixed_sequence      # or bonferroni (every grid threshold at delta / m)
  approve_grid: {start: -0.30, stop: 0.05, step: 0.005}   # fixed before any outcome is seen
  suggest_grid: {start: -0.30, stop: 0.05, step: 0.02}
  approve_requests: 20000     # uniform (free start, goal) rollouts: cheap here
  suggest_requests: 10000     # requests rejected at tau_a (about a quarter get a suggestion)
  test_requests: 20000
  test_suggest_requests: 5000
  seed: 0                     # the goal filter's sampler
