# Seed 000, Policy2: residual DDPG on the position-control baseline (tau = tau_ctl + tau_aug).
# Seed defaults: actor and critic of three 32-unit layers, learning rate 1e-3 for both,
# 2000 episodes of 500 steps (here 25 epochs x 10 cycles x 8 envs), reward from the error
# between designed and measured contact forces each step. The force reward is not a function
# of the goals, so HER is off. Other coefficients are the library defaults, not tuned here.
env:
  name: PusherPolicy2
  controller: baseline
  overrides: {reward_type: force}
algo:
  name: ddpg
  residual: true
  hidden: 32
  depth: 3
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  # Targets averaged every update (the library default, once per cycle with polyak 0.95, moved
  # them 24 times in a whole GPU run: Q stayed near -1 to -2.7 over 26k CPU updates, against a
  # discounted return of ~-22; benchmarks/RESULTS.md, "Pusher: RPL ... on the CPU").
  target_update: step
  polyak: 0.995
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
