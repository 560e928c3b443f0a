# FetchReach (dense reward) with SAC + HER from scratch, sized for a CPU in a few minutes.
# Departures from A.2 for a 6-epoch CPU run: lr 1e-3, per-step polyak 0.95, and a small
# initial temperature (dense -d rewards are ~0.1 per step, so A.2's alpha 0.2 would make the
# entropy bonus dominate the return).
env:
  name: FetchReach
  controller: null
  overrides: {reward_type: dense}
algo:
  name: sac
  hidden: 64
  depth: 2
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  alpha_lr: 1.0e-3
  batch_size: 256
  gamma: 0.98
  polyak: 0.95
  target_update: step
  init_alpha: 0.01
  learn_alpha: true
  action_l2: 0.05
train:
  num_envs: 8
  num_eval_envs: 16
  epochs: 10  # the test stops at the first epoch >= 0.9 (6 sufficed until a new CPU rounded differently)
  cycles_per_epoch: 5
  updates_per_cycle: 40
  buffer_size: 100000
  her_strategy: future
  her_k: 4
