# FetchReach (dense reward) with DDPG + HER from scratch, sized for a CPU in a few minutes;
# tests/test_train.py checks that it reaches 0.9 success. The base of td3.yaml, sac.yaml and
# sweep_lr.yaml. Residual variant: --set env.controller=p --set algo.residual=true
env:
  name: FetchReach
  controller: null
  overrides: {reward_type: dense}
algo:
  name: ddpg
  hidden: 64
  depth: 2
  batch_size: 256
  gamma: 0.98
  polyak: 0.95
  target_update: step  # per-cycle averaging (A.1) is too slow for a run this short
  action_l2: 0.05    # dense -d rewards make Q ~ 0.5, so A.1's 1.0 would swamp it
train:
  num_envs: 8
  eval: {envs: 16}
  epochs: 10  # at most: tests/test_train.py stops at the first epoch at 0.9
  cycles_per_epoch: 5
  updates_per_cycle: 160  # ~100 replays per new transition: 0.9 in under half the env steps of 40 (sweep_utd.yaml)
  buffer_size: 100000
  her: {strategy: future, k: 4}
