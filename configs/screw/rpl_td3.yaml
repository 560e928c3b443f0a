# Screw cap ("Twist-RL" report): TD3 residual over the axial-torque PD law, shaped reward
# (success bonus + progress - torque penalty), gamma 0.99 as in the report, pitch, friction,
# breakaway torque and inertia randomised per episode (task defaults); HER is off, as the report
# learns without relabelling. On the CPU (5 seeds, 14 epochs) it holds 1.00 success; the seeds
# whose actors start use 0.767-0.769 N m against the law's 0.775 (benchmarks/RESULTS.md).
env:
  name: ScrewCap
  controller: pd
  overrides: {reward_type: shaped, torque_penalty: 1.0}  # 1.0 per unit |a| (task default 0.05)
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
  # 1.0, not 0: the penalty anchors the residual to the PD law (benchmarks/RESULTS.md, Screw
  # cap, compares 0 and 1.0 at torque penalty 1.0).
  action_l2: 1.0
  residual: true
train:
  num_envs: 16
  num_eval_envs: 64
  epochs: 5
  cycles_per_epoch: 5
  updates_per_cycle: 40
  buffer_size: 200000
  her_strategy: none
# Applied when JAX runs on a GPU (rpl_jax.config.ACCELERATOR); --set still wins.
accelerator:
  train.num_envs: 512
  train.num_eval_envs: 256
  train.epochs: 30  # 30 epochs x 4 cycles x 500 = 60,000 updates
  train.cycles_per_epoch: 4
  train.updates_per_cycle: 500
  train.buffer_size: 2600000
  algo.batch_size: 1024
