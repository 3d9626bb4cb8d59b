# Offline pipeline of the tabletop manipulation task (issue 5): robosuite Panda, three vessels.
# Stages: python -m salt_ros.learning.tabletop_demos, python -m salt_ros.learning.tabletop_bc.

paths:
  demos: salt_ros/models/manip/demos.npz   # shipped: the BC data
  models: salt_ros/models/manip             # policy.pt (value.pt later), manifest.json
  artifacts: artifacts/manip                # not shipped: training logs

env:
  name: robosuite

threads: 2
workers: 2                  # simulation processes (one per core here)

sim:                        # salt_ros.envs.robosuite_tabletop.SimConfig
  control_freq: 10.0
  horizon: 500
  position_noise: 0.03
  joint_noise: 0.02
  lite_physics: true

expert:                     # salt_ros.experts.tabletop_expert.ExpertConfig
  action_noise: 0.05
  target_noise: 0.003
  gain: 1.0
  hover: 0.1
  lift: 0.15
  grasp_steps: 15
  seed: 0

demos:
  per_object: 100           # successful demonstrations kept per object
  max_steps: 200            # the expert lifts in about 40 steps
  seed_base: 1000000        # episode seeds of the demonstrations (evaluations use others)

bc:
  epochs: 100
  patience: 100
  batch_size: 256
  lr: 1.0e-3
  weight_decay: 1.0e-4
  val_fraction: 0.1
  seed: 0
  eval_every: 5
  network: {hidden: 1024, layers: 2, activation: relu}

bc_eval:
  rollouts: 50              # per checkpoint evaluation, goals cycling over the objects
  max_steps: 200            # checkpoint selection only; the final evaluation uses the horizon
  seed_base: 2000000
  final_rollouts: 210       # per-object success of the kept policy (70 per object)
  final_seed_base: 3000000

value:                      # salt_ros.learning.tabletop_value.TabletopValueConfig
  episodes: 400             # recorded policy episodes (the last held_out only score F1)
  held_out: 100
  seed_base: 4000000
  steps: 8000
  batch_size: 512
  lr: 1.0e-3
  min_lr: 1.0e-5
  start_weight: 0.5
  gamma_start: 0.9
  gamma_end: 0.9999          # episodes end as l crosses 0: anything less and the (1 - gamma)
                            # max{l, h} terms outweigh the target's tiny negative margin
  gamma_every: 500
  tau: 0.01
  seed: 0
  network: {hidden: 512, layers: 3, activation: tanh, value_scale: 0.0, structured: true}

table1:                     # salt_ros.evaluation.table1_manip
  seeds: 1                  # the paper: 10 (make manip-table1); one fits a session here
  pairs: 1000               # as in the paper
  candidates: 10000         # starts drawn per seed; the pairs with the smallest |V| are kept
  first_seed: 0
  value_file: value.pt
