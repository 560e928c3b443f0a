# Screw cap ("Twist-RL" report): TD3 residual over the axial-torque PD law, the task's shaped
# reward (success bonus + progress - 0.05 per unit |a|), gamma 0.99 as in the report, pitch,
# friction, breakaway torque and inertia randomised per episode (task defaults); HER is off, as
# the report learns without relabelling. One update per env step, as the report's TD3: with a
# twentieth of that, or with a torque penalty that makes trying cost more than success pays, TD3
# from scratch learns to do nothing (benchmarks/NOTES.md, "ScrewCap from scratch"). What it
# reaches: benchmarks/RESULTS.md.
env:
  name: ScrewCap
  controller: pd
algo:
  name: td3
  hidden: 256
  depth: 2
  actor_lr: 1.0e-4  # a tenth of the critic's: the actor moves slowly off the PD law
  critic_lr: 1.0e-3
  batch_size: 256
  gamma: 0.99
  polyak: 0.995
  target_update: step
  action_l2: 1.0  # the L2 penalty on the residual keeps it near the PD law
  residual: true
train:
  num_envs: 16
  eval: {envs: 64}
  epochs: 10
  cycles_per_epoch: 5
  updates_per_cycle: 800  # 16 envs x 50 steps per cycle: one update per env step
  buffer_size: 200000
  her: {strategy: none}
# Applied when JAX runs on a GPU (rpl_jax.config.ACCELERATOR); --set still wins.
# The same 256 sampled transitions per new one as on the CPU (1,024 x 1,600 per 128 x 50).
accelerator:
  train.num_envs: 128
  train.eval.envs: 256
  train.epochs: 10  # 10 epochs x 4 cycles x 1,600 = 64,000 updates, 256,000 env steps per seed
  train.cycles_per_epoch: 4
  train.updates_per_cycle: 1600
  train.buffer_size: 2600000
  algo.batch_size: 1024
