# RPL: SAC residual over FetchSlide controller 'slap' with the dense reward -d: issue 6 aims Slide
# at >= 0.8, which the seed's sparse-reward runs never passed (0.6). The squashed Gaussian sample is
# the residual: action = clip(f(s) + tanh(u)). Temperature and sizes as in
# configs/fetch_push/rpl_sac_dense.yaml.
env:
  name: FetchSlide
  controller: slap
  overrides: {reward_type: dense}
algo:
  name: sac
  hidden: 256
  depth: 2
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  alpha_lr: 3.0e-4
  batch_size: 256
  gamma: 0.98
  polyak: 0.995
  target_update: step
  init_alpha: 0.01
  learn_alpha: true
  action_l2: 0.0
  residual: true
train:
  num_envs: 16
  num_eval_envs: 64
  epochs: 5
  cycles_per_epoch: 5
  updates_per_cycle: 40
  buffer_size: 200000
  her_strategy: future
  her_k: 4
# Applied when JAX runs on a GPU (rpl_jax.config.ACCELERATOR); --set still wins.
accelerator:
  train.num_envs: 512
  train.num_eval_envs: 256
  train.epochs: 25
  train.cycles_per_epoch: 4
  train.updates_per_cycle: 500
  train.buffer_size: 2600000
  algo.batch_size: 1024
