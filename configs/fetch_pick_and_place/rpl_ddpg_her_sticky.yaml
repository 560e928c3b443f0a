# RPL: DDPG + HER residual over FetchPickAndPlace's 'sticky' controller (Residual Policy
# Learning report, sections 5.1-5.2), which scores 0.98 alone and repeats its last action at
# random: the residual over the sticky controller with the shipped recipe
# (rpl_ddpg_her_perfect.yaml with this controller), and the best-evaluated policy exported.
# Target >= 0.98 (benchmarks/RESULTS.md, acceptance table).
base: rpl_ddpg_her_perfect.yaml
env:
  controller: sticky
train:
  keep_best: true  # also exports each seed's best-evaluated policy (policy_best/)
