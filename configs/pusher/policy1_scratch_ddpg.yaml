# DDPG from scratch on PusherPolicy1: policy1_ddpg.yaml without the position-control law, the
# baseline each residual result there is measured against. On the CPU (3 seeds, 8 epochs,
# 320,000 env steps per seed) it learns nothing yet: final errors 100-200 % / 100-140 % and a
# force error of ~3 N against the law's 0.46 N (benchmarks/RESULTS.md, Pusher).
base: policy1_ddpg.yaml
env:
  controller: null
algo:
  residual: false
