# The actor's learning-rate sweep of the README's main job (the residual over imperfect at a
# push gain of 1.3), 3 seeds per point:
#   rpl-jax sweep configs/fetch_push/sweep_overshoot_lr.yaml
# The rate is traced: the 3 x 3 = 9 runs share one vmapped call. What it measured:
# benchmarks/NOTES.md, "The main job's actor learning rate".
base: rpl_ddpg_her_overshoot.yaml
seeds: 3
grid:
  algo.actor_lr: [3.0e-4, 1.0e-3, 3.0e-3]
