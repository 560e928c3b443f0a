# RPL: DDPG + HER residual over FetchPush's 'imperfect' controller (Residual Policy Learning
# report, sections 4 and 5.3.1), the README's quick start: scratch_ddpg_her.yaml with the
# controller and the residual recipe (docs/residual_recipe.md). On the CPU (5 seeds, 14 epochs)
# the kept policy never falls below 0.97 and ends at 1.00 (benchmarks/RESULTS.md, "The
# residual recipe"); the controller alone scores 1.00.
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
