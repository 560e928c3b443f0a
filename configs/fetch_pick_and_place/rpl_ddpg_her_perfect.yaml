# RPL: DDPG + HER residual over FetchPickAndPlace controller 'perfect' (seed 002 sections 5.1-5.2, 6.1, 6.3; A.1).
# On a GPU (the `accelerator:` block at the end): 1024 envs x 50 steps = 51,200 new transitions per cycle. A.1's
# 2 workers x 50 updates x batch 256 per cycle become 400 updates x batch 1024 per cycle;
# learning rates, gamma and HER k stay as in A.1; targets are averaged every update with
# polyak 0.995 (A.1: 0.95 once per 40 updates, i.e. ~0.9987 per update, but we run 400
# updates per cycle and only tens of cycles: the first GPU run with per-cycle averaging
# did not learn). The top level is sized for a CPU (minutes); `accelerator:` applies on a GPU.
env:
  name: FetchPickAndPlace
  controller: perfect
algo:
  name: ddpg
  hidden: 256
  depth: 3
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  batch_size: 256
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
  num_envs: 16
  num_eval_envs: 64
  epochs: 5
  cycles_per_epoch: 5
  updates_per_cycle: 40
  buffer_size: 200000
  her_strategy: future
  her_k: 4
# Applied when JAX runs on a GPU (rpl_jax.config.ACCELERATOR); --set still wins.
accelerator:
  train.num_envs: 1024
  train.num_eval_envs: 256
  train.epochs: 12
  train.cycles_per_epoch: 2
  train.updates_per_cycle: 400
  train.buffer_size: 4000000
  algo.batch_size: 1024
