# DDPG + HER from scratch on FetchPickAndPlace (Residual Policy Learning report, appendix A.1),
# the baseline RPL is compared with: ../fetch_push/scratch_ddpg_her.yaml (which explains the
# settings) on PickAndPlace. What it reaches: benchmarks/RESULTS.md.
base: ../fetch_push/scratch_ddpg_her.yaml
env:
  name: FetchPickAndPlace
# On a GPU four times the base's updates (2,000 per cycle, ~80 replays per new transition) and
# up to 60 epochs: measured on one H100, benchmarks/NOTES.md ("The update-to-data ratio").
accelerator:
  train.epochs: 60
  train.updates_per_cycle: 2000
