# RPL: SAC residual over FetchPushImperfect with the dense reward -d (seed 002 A.2, section 6.1's
# suggestion). The squashed Gaussian sample is the residual: action = clip(f(s) + tanh(u)).
# A.2's temperature 0.2 would swamp dense rewards of ~0.1 per step: start at 0.01 and learn it.
# GPU sizes (`accelerator:`) as in rpl_ddpg_her.yaml: one wide cycle of 2,048 envs and 2,000
# updates of 1,024 per epoch. So run on one H200 (session 24), 5 seeds passed 0.95 at 92.6 s
# with compiles, no epoch after any actor's start below 0.95 (benchmarks/RESULTS.md).
# The seed's burn-in rule is kept here: its critic loss rises steadily until it settles, so
# not_rising would have opened on the same epochs (replayed on that run).
# The residual is bounded (residual_scale 0.3: the env acts clip(f + 0.3 tanh(u))) and anchored
# to 0 (action_l2 0.3 on tanh(u)). At init the Gaussian's std is 1 (log_std's layer starts at
# 0), so during burn-in the frozen actor explores with |tanh(u)| ~ 0.6 around the controller.
# On the CPU (2 seeds, benchmarks/RESULTS.md) the classic setting (residual_scale 1.0,
# action_l2 0) fell from 0.81-0.89 to 0.02-0.06 in the actor's first epoch and was at 0.2-0.3
# after 40; the bound alone fell to 0.17-0.39, the anchor alone to 0.06-0.11; both together
# stayed at >= 0.75 and passed 0.95 by epoch 9.
env:
  name: FetchPush
  controller: imperfect
  overrides: {reward_type: dense}
algo:
  name: sac
  hidden: 256
  depth: 2
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  alpha_lr: 3.0e-4
  batch_size: 256
  gamma: 0.98
  polyak: 0.995
  target_update: step
  init_alpha: 0.01
  learn_alpha: true
  action_l2: 0.3       # with residual_scale, keeps the first actor epochs near the controller
  residual_scale: 0.3
  residual: true
  burn_in: true
  burn_in_beta: 0.005
  burn_in_monitor: critic
  burn_in_min_epochs: 3  # the critic loss can settle by chance before Q has propagated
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
  train.num_envs: 2048
  train.num_eval_envs: 256
  train.epochs: 25
  train.cycles_per_epoch: 1
  train.updates_per_cycle: 2000
  train.buffer_size: 2600000
  algo.batch_size: 1024
