# Chen, Dai and Kövecses' planar three-link pusher, Policy1: residual DDPG on their position-
# control baseline (tau = tau_ctl + tau_aug) with the paper's settings: actor and critic of three
# 32-unit layers, learning rate 1e-3, 2,000 episodes of 500 steps, a reward from the contact-force
# error (not goal-dependent: HER is off). The baseline alone ends at 11.4 % / 133.9 % translation /
# rotation error; the target is < 10 % on both (benchmarks/RESULTS.md, Pusher).
env:
  name: PusherPolicy1
  controller: baseline
  overrides: {reward_type: force}
algo:
  name: ddpg
  residual: true
  hidden: 32
  depth: 3
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  # Targets averaged every update: once per cycle (the library default, polyak 0.95) moves them
  # only 24 times in the GPU run (12 epochs x 2 cycles), too few for Q to approach the ~-22
  # discounted return (benchmarks/RESULTS.md, Pusher). Other coefficients: library defaults.
  target_update: step
  polyak: 0.995
train:
  num_envs: 8
  eval: {envs: 100}   # the paper evaluates 100 random final angles
  epochs: 25  # 25 epochs x 10 cycles x 8 envs: the paper's 2,000 episodes
  cycles_per_epoch: 10
  updates_per_cycle: 50
  buffer_size: 1000000  # all 2,000 episodes
  her: {strategy: none}
# Applied when JAX runs on a GPU (rpl_jax.config.ACCELERATOR); --set still wins. 128 envs per
# seed collect 128 episodes of 500 steps per cycle: the paper's 2,000 episodes after 16 cycles
# (8 epochs); the 12 epochs below collect 3,072.
accelerator:
  train.num_envs: 128
  train.epochs: 12
  train.cycles_per_epoch: 2
  train.updates_per_cycle: 1000
  train.buffer_size: 1600000
  algo.batch_size: 1024
