# Learning-rate x width sweep of DDPG + HER on FetchReach (dense), 3 seeds per point:
#   rpl-jax sweep configs/fetch_reach/sweep_lr.yaml
# The learning rates are traced: the 4 x 3 = 12 runs of each width share one vmapped call.
# The width changes shapes, so each width is its own group (2 groups, one after another).
base: ddpg.yaml
seeds: 3
grid:
  algo.actor_lr: [3.0e-4, 1.0e-3]
  algo.critic_lr: [3.0e-4, 1.0e-3]
  algo.hidden: [64, 128]
