# RPL: DDPG + HER residual over FetchPush's 'imperfect' controller (Residual Policy Learning
# report, sections 4 and 5.3.1): scratch_ddpg_her.yaml with the controller and the residual
# recipe (docs/residual_recipe.md). The controller alone scores 1.00; on the CPU (5 seeds, 14
# epochs) the kept policy never falls below 0.98 and ends at 1.00 (benchmarks/RESULTS.md, "The
# residual recipe"). The README's main job, rpl_ddpg_her_overshoot.yaml, is this over a
# controller with room to improve.
base: scratch_ddpg_her.yaml
env:
  controller: imperfect
algo:
  residual: true
train:
  epochs: 14
# On a GPU one wide cycle per epoch (2,048 envs, 2,000 updates of 1,024): a GPU epoch is bound
# by its chained control steps, so few long rollouts beat many short ones.
accelerator:
  train.num_envs: 2048
  train.cycles_per_epoch: 1
  train.updates_per_cycle: 2000
