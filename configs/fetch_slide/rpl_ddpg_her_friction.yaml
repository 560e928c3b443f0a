# RPL: DDPG + HER residual over FetchSlide controller 'friction' (seed 002 sections 5.1-5.2, 6.1, 6.3; A.1).
# Sized for one GPU: 1024 envs x 50 steps = 51,200 new transitions per cycle. A.1's
# 2 workers x 50 updates x batch 256 per cycle become 400 updates x batch 1024 per cycle;
# learning rates, gamma and HER k stay as in A.1; targets are averaged every update with
# polyak 0.995 (A.1: 0.95 once per 40 updates, i.e. ~0.9987 per update, but we run 400
# updates per cycle and only tens of cycles: the first GPU run with per-cycle averaging
# did not learn). On a CPU run it with
#   --set train.num_envs=16 --set algo.batch_size=256 --set train.buffer_size=200000
env:
  name: FetchSlide
  controller: friction
algo:
  name: ddpg
  hidden: 256
  depth: 3
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  batch_size: 1024
  gamma: 0.98
  polyak: 0.995
  target_update: step  # A.1 averages once per cycle; with few, long cycles that freezes the targets
  action_l2: 1.0
  random_eps: 0.3
  noise_eps: 0.2
  residual: true
  burn_in: true
  burn_in_beta: 0.005
  burn_in_monitor: critic
train:
  num_envs: 1024
  num_eval_envs: 256
  epochs: 12
  cycles_per_epoch: 2
  updates_per_cycle: 400
  buffer_size: 4000000
  her_strategy: future
  her_k: 4
