# RPL: DDPG + HER residual over FetchPushSlippery (Residual Policy Learning report, section
# 5.3.2): FetchPush's push controller on a table-object friction of 0.1 instead of 1.0, where
# it fails alone (0.00); the target is >= 0.9 (benchmarks/RESULTS.md, the acceptance table).
# scratch_ddpg_her.yaml with the controller and the residual recipe (docs/residual_recipe.md).
base: scratch_ddpg_her.yaml
env:
  controller: slippery  # the push controller; its env overrides set the 0.1 friction
algo:
  residual: true
