# DDPG + HER from scratch on FetchPush (Residual Policy Learning report, appendix A.1): the
# baseline RPL is compared with, and the base of every Fetch DDPG + HER config here (the other
# tasks' scratch_ddpg_her.yaml and every rpl_ddpg_her*.yaml). The top level is sized for a CPU
# (minutes), `accelerator:` for a GPU. What it reaches on each task: benchmarks/RESULTS.md.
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
  polyak: 0.995  # per update, not A.1's 0.95 per cycle
  target_update: step  # A.1 averages once per cycle; with few, long cycles that freezes the targets
  action_l2: 1.0
  random_eps: 0.3
  noise_eps: 0.2
  residual: false
train:
  num_envs: 16
  eval: {envs: 64}
  epochs: 5
  cycles_per_epoch: 5
  updates_per_cycle: 40
  buffer_size: 200000
  her: {strategy: future, k: 4}
# Applied when JAX runs on a GPU (rpl_jax.config.ACCELERATOR); --set still wins. A cycle brings
# 512 envs x 50 steps = 25,600 new transitions for 500 updates of 1,024, so each transition is
# replayed ~20 times (A.1: 100 transitions and 50 updates of 256 per worker, ~128).
accelerator:
  train.num_envs: 512
  train.eval.envs: 256
  train.epochs: 25
  train.cycles_per_epoch: 4
  train.updates_per_cycle: 500
  train.buffer_size: 2600000
  algo.batch_size: 1024
