env:
  name: PegInHole
  controller: keyframes
  overrides:
    reward_type: sparse
  controller_params: {}
algo:
  name: sac
  hidden: 256
  depth: 2
  actor_lr: 0.0003
  critic_lr: 0.0003
  gamma: 0.98
  polyak: 0.995
  target_update: step
  batch_size: 256
  action_l2: 0.3
  residual_scale: null
  random_eps: 0.3
  noise_eps: 0.2
  td3:
    policy_noise: 0.2
    noise_clip: 0.5
    policy_delay: 2
  sac:
    alpha_lr: 0.0003
    init_alpha: 0.01
    learn_alpha: true
    target_entropy: null
    log_std_min: -20.0
    log_std_max: 2.0
    init_log_std: null
  obs_clip: 200.0
  norm_clip: 5.0
  norm_eps: 0.01
  residual: true
  train_controller: false
  controller_lr: 0.001
train:
  num_envs: 8
  eval:
    mode: phase
    every: 1
    envs: 32
  epochs: 5
  cycles_per_epoch: 2
  updates_per_cycle: 400
  buffer_size: 200000
  warmup_steps: 0
  her:
    strategy: none
    k: 4.0
  seed: 0
  checkpoint_every: 10
  keep_best: false
  devices: 1
  replay_shards: null
