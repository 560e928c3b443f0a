# Screw cap (seed 001) from scratch with TD3: the comparison for rpl_td3.yaml.
env:
  name: ScrewCap
  controller: null
  overrides: {reward_type: shaped, torque_penalty: 1.0}  # the reward of rpl_td3.yaml
algo:
  name: td3
  hidden: 256
  depth: 2
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  batch_size: 256
  gamma: 0.99
  polyak: 0.995
  target_update: step
  action_l2: 0.0
  residual: false
train:
  num_envs: 16
  num_eval_envs: 64
  epochs: 5
  cycles_per_epoch: 5
  updates_per_cycle: 40
  buffer_size: 200000
  her_strategy: none
# Applied when JAX runs on a GPU (rpl_jax.config.ACCELERATOR); --set still wins.
accelerator:
  train.num_envs: 512
  train.num_eval_envs: 256
  train.epochs: 30  # as rpl_td3.yaml
  train.cycles_per_epoch: 4
  train.updates_per_cycle: 500
  train.buffer_size: 2600000
  algo.batch_size: 1024
