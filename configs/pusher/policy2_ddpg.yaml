# Chen, Dai and Kövecses' planar three-link pusher, Policy2: policy1_ddpg.yaml (which explains
# the settings) on the Policy2 task, residual DDPG on the position-control baseline (tau =
# tau_ctl + tau_aug). The baseline alone ends at 17.2 % / 130.1 % translation / rotation error;
# the target is < 10 % on both (benchmarks/RESULTS.md, Pusher).
base: policy1_ddpg.yaml
env:
  name: PusherPolicy2
