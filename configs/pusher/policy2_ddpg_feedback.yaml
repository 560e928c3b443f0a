# Seed 000, Policy2: residual DDPG on the closed-loop 'feedback' controller (benchmarks/RESULTS.md: alone it
# ends within 5 % on both errors). Unlike policy2_ddpg.yaml (the seed's defaults, whose notes
# follow), the residual must not spoil a controller that already succeeds: on the CPU
# (RESULTS.md, "Pusher: RPL over the feedback controller on the CPU") the library's exploration
# (30 % uniformly random actions) and an actor trained from the start wrecked it within one
# epoch. With critic burn-in, no random actions, noise 0.05, actor_lr 1e-4, action_l2 10 and
# per-update targets (variant H), the residual lowered the force error by 15-20 % for 9
# epochs at 1.00 success, then one seed of two collapsed; with action_l2 100 instead of 10, 3 seeds
# held 1.00 for 35 epochs at a 20 % lower force error: CPU evidence, not yet the GPU run.
env:
  name: PusherPolicy2
  controller: feedback
  overrides: {reward_type: force}
algo:
  name: ddpg
  residual: true
  hidden: 32
  depth: 3
  actor_lr: 1.0e-4
  critic_lr: 1.0e-3
  # Targets averaged every update (the library default, once per cycle with polyak 0.95, moved
  # them 24 times in a whole GPU run: Q stayed near -1 to -2.7 over 26k CPU updates, against a
  # discounted return of ~-22; benchmarks/RESULTS.md, "Pusher: RPL ... on the CPU").
  target_update: step
  polyak: 0.995
  # 100, not 10: on the CPU (3 seeds x 40 epochs, RESULTS.md "Pusher: the residual's penalty")
  # action_l2 10 fell below 1.00 eval success in 5-8 epochs per seed (Policy1: 6-16), 100 in none.
  action_l2: 100.0
  random_eps: 0.0
  noise_eps: 0.05
train:
  num_envs: 8
  num_eval_envs: 100   # the seed evaluates 100 random final angles
  epochs: 25
  cycles_per_epoch: 10
  updates_per_cycle: 50
  buffer_size: 1000000  # all 2000 episodes
  her_strategy: none
# Applied when JAX runs on a GPU (rpl_jax.config.ACCELERATOR); --set still wins. 128 envs per
# seed collect 128 episodes of 500 steps per cycle: the seed's 2,000 episodes after 16 cycles
# (8 epochs); the 12 epochs below run 3,072.
accelerator:
  train.num_envs: 128
  train.epochs: 12
  train.cycles_per_epoch: 2
  train.updates_per_cycle: 1000
  train.buffer_size: 1600000
  algo.batch_size: 1024
