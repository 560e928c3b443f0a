# RPL over FetchPushSlippery's controller tuned for the 0.1 friction: push_gain 0.05, found by
# `rpl-jax tune ... --estimator smoothed` (benchmarks/results/tune_slippery_smoothed_cpu.yaml;
# its success alone and with the residual: benchmarks/RESULTS.md).
base: rpl_ddpg_her_slippery.yaml
env:
  controller_params:
    push_gain: 0.05
