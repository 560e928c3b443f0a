# Screw cap ("Twist-RL" report) from scratch with TD3, the comparison for rpl_td3.yaml: its
# reward, sizes and TD3 settings with no controller. What it reaches: benchmarks/RESULTS.md.
base: rpl_td3.yaml
env:
  controller: null
algo:
  actor_lr: 1.0e-3
  action_l2: 0.0  # no residual to anchor
  residual: false
