# Chen, Dai and Kövecses' pusher, Policy2: residual DDPG over the closed-loop 'feedback'
# controller, which alone ends at 2.5 % / 1.2 % translation / rotation error (100 of 100 under
# 10 %): policy1_ddpg_feedback.yaml (which explains the settings) on the Policy2 task.
# What the residual reaches: benchmarks/RESULTS.md, Pusher.
base: policy1_ddpg_feedback.yaml
env:
  name: PusherPolicy2
