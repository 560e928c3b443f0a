# RPL: SAC residual over PegInHole's 'keyframes' controller with the dense reward (Residual
# Policy Learning report, section 5.5 and appendix B.4; docs/peg_in_hole.md): the SAC settings
# of ../fetch_push/rpl_sac_dense.yaml (which explains them) on a task without goals, so no HER.
# Episodes are 500 steps; the top level is sized for a CPU, `accelerator:` for a GPU.
base: ../fetch_push/rpl_sac_dense.yaml
env:
  name: PegInHole
  controller: keyframes
  overrides: {reward_type: dense}
train:
  num_envs: 8
  eval: {envs: 32}
  epochs: 10
  cycles_per_epoch: 2
  updates_per_cycle: 400
  her: {strategy: none}
accelerator:
  train.num_envs: 256
  train.eval.envs: 256
  train.epochs: 20
  train.cycles_per_epoch: 1
  train.updates_per_cycle: 2000
  train.buffer_size: 2560000
  algo.batch_size: 1024
