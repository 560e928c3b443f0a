# RPL: DDPG + HER residual over FetchSlide's 'slap' controller (Residual Policy Learning
# report, sections 5.1-5.2; appendix A.1), which scores 0.19 alone: scratch_ddpg_her.yaml with
# the controller and the residual recipe (docs/residual_recipe.md). The target is at least
# from scratch's best (benchmarks/RESULTS.md, the acceptance table).
base: scratch_ddpg_her.yaml
env:
  controller: slap
algo:
  residual: true
