# RPL: DDPG + HER residual over FetchPickAndPlace controller 'sticky' (seed 002 sections 5.1-5.2, 6.1, 6.3; A.1).
# On a GPU (the `accelerator:` block at the end): 512 envs x 50 steps = 25,600 new transitions
# and 500 updates of batch 1,024 per cycle, so each transition is replayed ~20 times (A.1 with
# HER baselines' 2 episodes per cycle: 100 transitions and 50 updates of 256 per worker, ~128).
# Learning rates, gamma and HER k stay as in A.1. Targets are averaged every update with
# polyak 0.995: A.1 averages 0.95 once per cycle, which with few, long cycles froze the
# targets in our first GPU run. TD targets are clipped to [-1/(1-gamma), 0] = [-50, 0], the
# range of a sparse -1/0 return (HER baselines' clip_return). Burn-in lasts at least
# burn_in_min_epochs (in the CPU quick start our critic loss settled by chance after two
# epochs, with Q still far from its value, and the actor then wrecked the controller).
# algo.actor_warmup (a learning-rate ramp after burn-in, seed 002 section 6's hypothesis for
# the dip) is off: it did not soften the dip in two CPU comparisons (benchmarks/RESULTS.md).
# The top level is sized for a CPU (minutes); `accelerator:` applies on a GPU.
# The residual sees the controller's drawn action (observe_base), is bounded to 0.3 of the
# action range (residual_scale) and explores over a per-env noise ladder (noise_spread): on one
# H100 (session 15, 5 seeds, benchmarks/RESULTS.md) this recipe had no post-burn-in dip and
# its exported policies succeeded 0.961-0.984 over 1,024 episodes (the controller alone 0.69).
# The classic RPL setting (--set algo.residual_scale=1.0 algo.observe_base=false
# algo.noise_spread=0.0) fell to ~0.2 after burn-in on the CPU and stayed below 0.8 on an H200.
# keep_best also exports each seed's best-evaluated policy (policy_best/; DDPG swings between epochs).
env:
  name: FetchPickAndPlace
  controller: sticky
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
  residual: true
  burn_in: true
  burn_in_beta: 0.005
  burn_in_monitor: critic
  burn_in_min_epochs: 3  # the critic loss can settle by chance before Q has propagated
  observe_base: true    # the actor and critic see the sticky controller's action of the step
  residual_scale: 0.3   # the env acts clip(f + 0.3 r)
  noise_spread: 1.0     # exploration noise from none (first env) to the full A.1 noise (last)
train:
  num_envs: 16
  num_eval_envs: 64
  epochs: 5
  cycles_per_epoch: 5
  updates_per_cycle: 40
  buffer_size: 200000
  her_strategy: future
  her_k: 4
  keep_best: true
# Applied when JAX runs on a GPU (rpl_jax.config.ACCELERATOR); --set still wins.
accelerator:
  train.num_envs: 512
  train.num_eval_envs: 256
  train.epochs: 25
  train.cycles_per_epoch: 4
  train.updates_per_cycle: 500
  train.buffer_size: 2600000
  algo.batch_size: 1024
