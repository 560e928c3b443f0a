# RPL: DDPG + HER residual over FetchPushSlippery (Residual Policy Learning report, section
# 5.3.2): FetchPush's push controller on a table-object friction of 0.1 instead of 1.0, where
# it fails alone (0.00); the target is >= 0.9 (benchmarks/RESULTS.md, the acceptance table).
# scratch_ddpg_her.yaml with the controller and the residual recipe (docs/residual_recipe.md).
base: scratch_ddpg_her.yaml
env:
  controller: slippery  # the push controller; its env overrides set the 0.1 friction
algo:
  residual: true
# On a GPU four times the base's updates (2,000 per cycle, ~80 replays per new transition):
# measured on one H200, benchmarks/NOTES.md ("The residual at four times the updates").
accelerator:
  train.updates_per_cycle: 2000
