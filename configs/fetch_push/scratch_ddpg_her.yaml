# DDPG + HER from scratch on FetchPush (seed 002 A.1), the baseline RPL is compared with.
# On a GPU (the `accelerator:` block at the end): 512 envs x 50 steps = 25,600 new transitions
# and 500 updates of batch 1,024 per cycle, so each transition is replayed ~20 times (A.1 with
# HER baselines' 2 episodes per cycle: 100 transitions and 50 updates of 256 per worker, ~128).
# Learning rates, gamma and HER k stay as in A.1. Targets are averaged every update with
# polyak 0.995: A.1 averages 0.95 once per cycle, which with few, long cycles froze the
# targets in our first GPU run. TD targets are clipped to [-1/(1-gamma), 0] = [-50, 0], the
# range of a sparse -1/0 return (HER baselines' clip_return).
# The top level is sized for a CPU (minutes); `accelerator:` applies on a GPU.
env:
  name: FetchPush
  controller: null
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
  target_min: -50.0  # -1 / (1 - gamma)
  target_max: 0.0
  action_l2: 1.0
  random_eps: 0.3
  noise_eps: 0.2
  residual: false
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
  train.num_envs: 512
  train.num_eval_envs: 256
  train.epochs: 25
  train.cycles_per_epoch: 4
  train.updates_per_cycle: 500
  train.buffer_size: 2600000
  algo.batch_size: 1024
