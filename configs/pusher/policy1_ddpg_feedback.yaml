# Chen, Dai and Kövecses' pusher, Policy1: residual DDPG over the closed-loop 'feedback'
# controller, which alone ends at 4.9 % / 3.5 % translation / rotation error (100 of 100 under
# 10 %): policy1_ddpg.yaml with settings that keep a controller that already succeeds intact
# (no random actions, small noise, a slow actor, a strong pull of the residual to zero).
# What the residual reaches: benchmarks/RESULTS.md, Pusher.
base: policy1_ddpg.yaml
env:
  controller: feedback
algo:
  actor_lr: 1.0e-4  # a tenth of the critic's: the actor moves slowly off the controller
  # A strong pull of the residual to zero (benchmarks/RESULTS.md, "Pusher: the residual's
  # penalty decides stability", compares 10, 30 and 100).
  action_l2: 100.0
  random_eps: 0.0  # exploration is only small Gaussian noise around the controller
  noise_eps: 0.05
