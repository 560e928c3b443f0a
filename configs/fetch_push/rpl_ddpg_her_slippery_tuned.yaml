# RPL over FetchPushSlippery's controller tuned for the 0.1 friction: push_gain 0.05
# (`rpl-jax tune ... --estimator smoothed`, benchmarks/results/tune_slippery_smoothed_cpu.yaml;
# 0.93 success alone on the earlier Fetch physics, 0.00 at the default 0.5).
base: rpl_ddpg_her_slippery.yaml
env:
  controller_params:
    push_gain: 0.05
