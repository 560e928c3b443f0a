# DDPG + HER from scratch on NutAssembly (Residual Policy Learning report, section 5.4 and
# appendix A.1), the baseline RPL over its controller is compared with: the Fetch DDPG + HER
# settings (../fetch_push/scratch_ddpg_her.yaml, which explains them) on the nut. Episodes are
# 500 steps, so the top level, sized for a CPU, collects few of them: a smoke test, not a
# training run.
base: ../fetch_push/scratch_ddpg_her.yaml
env:
  name: NutAssembly
train:
  num_envs: 16
  eval: {envs: 16}
  epochs: 3
  cycles_per_epoch: 2
# On a GPU one cycle of 128 episodes (64,000 transitions) per epoch for 2,000 updates of 1,024,
# about 32 replays per new transition, the ratio that decides time to success on the Fetch
# tasks (benchmarks/NOTES.md, "The update-to-data ratio").
accelerator:
  train.num_envs: 128
  train.eval.envs: 128
  train.epochs: 40
  train.cycles_per_epoch: 1
  train.updates_per_cycle: 2000
