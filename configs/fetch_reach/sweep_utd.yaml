# Update-to-data sweep of DDPG + HER on FetchReach (dense), 5 seeds per point:
#   rpl-jax sweep configs/fetch_reach/sweep_utd.yaml
# A cycle brings 8 envs x 50 steps = 400 transitions; 10, 40 and 160 updates of 256 replay each
# about 6, 26 and 102 times. The count changes the compiled loop, so each point is its own group.
# What it measured: benchmarks/NOTES.md, "The update-to-data ratio".
base: ddpg.yaml
seeds: 5
grid:
  train.updates_per_cycle: [10, 40, 160]
