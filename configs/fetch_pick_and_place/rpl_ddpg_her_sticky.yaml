# RPL: DDPG + HER residual over FetchPickAndPlace's 'sticky' controller (Residual Policy
# Learning report, sections 5.1-5.2), which scores 0.98 alone and repeats its last action at
# random: rpl_ddpg_her_perfect.yaml with this controller, a residual that sees its draw, and
# the best-evaluated policy exported. Target >= 0.98 (benchmarks/RESULTS.md, acceptance table).
base: rpl_ddpg_her_perfect.yaml
env:
  controller: sticky
algo:
  observe_base: true  # the actor and critic see the sticky controller's action of the step
train:
  keep_best: true  # also exports each seed's best-evaluated policy (policy_best/)
