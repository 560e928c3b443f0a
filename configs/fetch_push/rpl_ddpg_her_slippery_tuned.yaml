# RPL over FetchPushSlippery's controller tuned for the 0.1 friction (issue 11's second task):
# push_gain 0.05 (`rpl-jax tune ... --estimator smoothed`, benchmarks/results/
# tune_slippery_smoothed_cpu.yaml; 0.93 success alone, 0.00 at the default 0.5), under a residual
# bounded to 0.3 of the action range. On one H100 (session 15, 5 seeds): 0.95 in the actor's
# first epoch on every seed and 0.95-1.00 after 25 epochs; with residual_scale 1.0 the first
# actor epoch fell to 0.80-0.94 and the runs ended at 0.92-0.96 (benchmarks/RESULTS.md).
base: rpl_ddpg_her_slippery.yaml
env:
  controller_params:
    push_gain: 0.05
algo:
  residual_scale: 0.3
