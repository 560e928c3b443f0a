# DDPG + HER from scratch on FetchPush (seed 002 A.1), the baseline RPL is compared with.
# Sized for a GPU: 2048 envs x 50 steps = 102,400 new transitions per cycle. A.1's
# 2 workers x 50 updates x batch 256 per cycle become 100 updates x batch 2048 per cycle;
# learning rates, gamma, polyak (per cycle) and HER k stay as in A.1. On a CPU run it with
#   --set train.num_envs=16 --set algo.batch_size=256 --set train.buffer_size=200000
env:
  name: FetchPush
  controller: null
algo:
  name: ddpg
  hidden: 256
  depth: 3
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  batch_size: 2048
  gamma: 0.98
  polyak: 0.95
  target_update: cycle
  action_l2: 1.0
  random_eps: 0.3
  noise_eps: 0.2
  residual: false
  burn_in: false
  burn_in_beta: 0.005
  burn_in_monitor: critic
train:
  num_envs: 2048
  num_eval_envs: 512
  epochs: 20
  cycles_per_epoch: 4
  updates_per_cycle: 100
  buffer_size: 4000000
  her_strategy: future
  her_k: 4
