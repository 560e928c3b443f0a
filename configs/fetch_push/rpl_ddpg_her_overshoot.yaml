# The README's quick start: RPL (DDPG + HER residual, the residual recipe of
# docs/residual_recipe.md) over FetchPush's 'imperfect' controller pushing with a gain of 1.3
# instead of 0.5, so it overshoots and loses the box in about one episode in five: 0.78 alone,
# about the Residual Policy Learning report's level for FetchPushImperfect (its Figure 3).
# On the 2-core CPU (5 seeds, 11 epochs) the residual lifts it above 0.9 (benchmarks/RESULTS.md,
# "The residual recipe"); rpl_ddpg_her.yaml is the same over the controller as shipped (1.00 alone).
base: rpl_ddpg_her.yaml
env:
  controller_params:
    push_gain: 1.3
train:
  epochs: 11
