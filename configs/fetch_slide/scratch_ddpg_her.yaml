# DDPG + HER from scratch on FetchSlide (Residual Policy Learning report, appendix A.1), the
# baseline RPL is compared with: ../fetch_push/scratch_ddpg_her.yaml (which explains the
# settings) on Slide. What it reaches: benchmarks/RESULTS.md.
base: ../fetch_push/scratch_ddpg_her.yaml
env:
  name: FetchSlide
