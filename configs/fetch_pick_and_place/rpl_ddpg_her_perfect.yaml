# RPL: DDPG + HER residual over FetchPickAndPlace's 'perfect' controller (Residual Policy
# Learning report, sections 5.1-5.2), which scores 1.00 alone: ../fetch_push/scratch_ddpg_her.yaml
# on PickAndPlace with the controller and the residual recipe (docs/residual_recipe.md). The target is >= 0.98
# (benchmarks/RESULTS.md, the acceptance table).
base: ../fetch_push/scratch_ddpg_her.yaml
env:
  name: FetchPickAndPlace
  controller: perfect
algo:
  residual: true
