# RPL: DDPG + HER residual over FetchSlide's 'slap' controller (Residual Policy Learning
# report, sections 5.1-5.2; appendix A.1), which scores 0.19 alone: ../fetch_push/scratch_ddpg_her.yaml
# on Slide with the controller and the residual recipe (docs/residual_recipe.md). The target is at least
# from scratch's best (benchmarks/RESULTS.md, the acceptance table).
base: ../fetch_push/scratch_ddpg_her.yaml
env:
  name: FetchSlide
  controller: slap
algo:
  residual: true
