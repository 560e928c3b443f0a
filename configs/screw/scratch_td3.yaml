# Screw cap (seed 001) from scratch with TD3: the comparison for rpl_td3.yaml.
env:
  name: ScrewCap
  controller: null
  overrides: {reward_type: shaped}
algo:
  name: td3
  hidden: 256
  depth: 2
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  batch_size: 1024
  gamma: 0.99
  polyak: 0.995
  target_update: step
  action_l2: 0.0
  residual: false
  burn_in: false
  burn_in_beta: 0.005
  burn_in_monitor: critic
train:
  num_envs: 1024
  num_eval_envs: 256
  epochs: 12
  cycles_per_epoch: 2
  updates_per_cycle: 400
  buffer_size: 4000000
  her_strategy: none
