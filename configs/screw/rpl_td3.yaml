# Screw cap (seed 001): TD3 residual over the axial-torque PD law, shaped reward (success
# bonus + progress - torque penalty), gamma 0.99 as the seed. Torque penalty 1.0 per unit |a|
# (the task default is 0.05): on the CPU it took the residual's mean torque to 0.705-0.722 N m,
# under the PD law's 0.775, at 1.00 success; every seed first collapsed to 0 success when its
# actor started and recovered ~5,600 updates later (RESULTS.md, "Screw cap: the thread
# fixed"). Randomised pitch, friction, breakaway torque and inertia per episode (task
# defaults). HER is off: the shaped reward's progress term is goal-dependent but the seed
# learns without relabelling.
env:
  name: ScrewCap
  controller: pd
  overrides: {reward_type: shaped, torque_penalty: 1.0}
algo:
  name: td3
  hidden: 256
  depth: 2
  actor_lr: 1.0e-4  # 1e-3 collapsed 4 of 5 GPU seeds right after burn-in (run 1, before the thread fix)
  critic_lr: 1.0e-3
  batch_size: 256
  gamma: 0.99
  polyak: 0.995
  target_update: step
  # 1.0, not 0: at torque penalty 1.0 (CPU, thread fixed), l2 0 collapsed every seed for good;
  # with 1.0 every seed recovered to 1.00 success.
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
  train.epochs: 30  # run 1 had 20; the CPU collapse lasted 4,000-5,600 updates: 1-3 of these epochs
  train.cycles_per_epoch: 4
  train.updates_per_cycle: 500
  train.buffer_size: 2600000
  algo.batch_size: 1024
