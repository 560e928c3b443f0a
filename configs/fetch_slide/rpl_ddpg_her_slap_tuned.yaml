# RPL: DDPG + HER residual over FetchSlide's 'slap_tuned' controller (one strike from rest,
# fitted to this task's pads; 0.46 alone): rpl_ddpg_her_slap.yaml with this controller. The
# target is >= 0.97 (benchmarks/RESULTS.md, the acceptance table).
base: rpl_ddpg_her_slap.yaml
env:
  controller: slap_tuned
# Its measured runs (benchmarks/RESULTS.md) used the Push base's 500 updates per cycle, not the
# 2,000 of rpl_ddpg_her_slap.yaml.
accelerator:
  train.updates_per_cycle: 500
