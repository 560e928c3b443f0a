# FetchReach (dense reward) with TD3 + HER from scratch, sized for a CPU in a few minutes:
# ddpg.yaml with TD3 (tests/test_train.py checks that it reaches 0.9 success).
# Residual variant: --set env.controller=p --set algo.residual=true
base: ddpg.yaml
algo:
  name: td3
