# RPL: SAC residual over NutAssembly's 'state_machine' controller with robosuite's staged reward
# (reaching, grasping, lifting, hovering; docs/nut_assembly.md), the SAC the Residual Policy
# Learning report tried on nut assembly (section 5.4, appendix A.2): the SAC settings of
# ../peg/rpl_sac_dense.yaml, which has the same 500-step episodes, on the nut. The staged reward
# reads the gripper and the grasp, so HER cannot relabel it (the base has none). The top level
# is sized for a CPU; `accelerator:` as the nut's DDPG config (rpl_ddpg_her.yaml).
base: ../peg/rpl_sac_dense.yaml
env:
  name: NutAssembly
  controller: state_machine
  overrides: {reward_type: staged}
accelerator:
  train.num_envs: 128
  train.eval.envs: 128
  train.epochs: 40
