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
# On a GPU four times the base's updates (2,000 per cycle, ~80 replays per new transition):
# measured on one H200, benchmarks/NOTES.md ("The residual at four times the updates").
accelerator:
  train.updates_per_cycle: 2000
