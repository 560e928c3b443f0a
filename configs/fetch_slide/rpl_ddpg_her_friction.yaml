# RPL: DDPG + HER residual over FetchSlide's 'friction' controller (Residual Policy Learning
# report, sections 5.1-5.2), which scores 0.11 alone: rpl_ddpg_her_slap.yaml with this
# controller. What it reaches: benchmarks/RESULTS.md.
base: rpl_ddpg_her_slap.yaml
env:
  controller: friction
