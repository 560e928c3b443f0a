# DDPG from scratch on PusherPolicy2: policy2_ddpg.yaml without the position-control law
# (policy1_scratch_ddpg.yaml on Policy2's trajectory). What it reaches: benchmarks/RESULTS.md.
base: policy2_ddpg.yaml
env:
  controller: null
algo:
  residual: false
