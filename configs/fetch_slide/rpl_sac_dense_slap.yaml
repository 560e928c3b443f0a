# RPL: SAC residual over FetchSlide's 'slap' controller (0.19 alone) with the dense reward -d:
# the SAC residual of ../fetch_push/rpl_sac_dense.yaml on Slide, aimed at >= 0.8 success, which
# the sparse-reward residuals (rpl_ddpg_her_*.yaml) do not reach (benchmarks/RESULTS.md).
base: ../fetch_push/rpl_sac_dense.yaml
env:
  name: FetchSlide
  controller: slap
algo:
  action_l2: 0.0  # no anchor to the controller: the residual may change the strike
# Applied when JAX runs on a GPU: 4 cycles of 512 envs and 500 updates of 1,024 per epoch.
accelerator:
  train.num_envs: 512
  train.cycles_per_epoch: 4
  train.updates_per_cycle: 500
