# FetchReach (dense reward) with SAC + HER from scratch, sized for a CPU in a few minutes.
# A.2 settings where they suit a short run: per-step polyak 0.995, lr 3e-4, init alpha 0.2.
env:
  name: FetchReach
  controller: null
  overrides: {reward_type: dense}
algo:
  name: sac
  hidden: 64
  depth: 2
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  alpha_lr: 3.0e-4
  batch_size: 256
  gamma: 0.98
  polyak: 0.995
  target_update: step
  init_alpha: 0.2
  learn_alpha: true
train:
  num_envs: 8
  num_eval_envs: 16
  epochs: 10
  cycles_per_epoch: 5
  updates_per_cycle: 20
  buffer_size: 100000
  her_strategy: future
  her_k: 4
