# RPL: SAC residual over FetchPush's 'imperfect' controller with the dense reward -d (Residual
# Policy Learning report, appendix A.2 and the suggestion of its section 6.1). The squashed
# Gaussian sample is the residual: action = clip(f(s) + 0.3 tanh(u)) (docs/residual_recipe.md).
# A.2's temperature 0.2 would swamp dense rewards of ~0.1 per step: it starts at 0.01 and is
# learned. GPU sizes as in rpl_ddpg_her.yaml; what it reaches: benchmarks/RESULTS.md.
env:
  name: FetchPush
  controller: imperfect
  overrides: {reward_type: dense}
algo:
  name: sac
  hidden: 256
  depth: 2
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  batch_size: 256
  gamma: 0.98
  polyak: 0.995
  target_update: step
  sac: {alpha_lr: 3.0e-4, init_alpha: 0.01, learn_alpha: true}
  action_l2: 0.3       # with residual_scale, keeps the first actor epochs near the controller
  residual: true
train:
  num_envs: 16
  eval: {envs: 64}
  epochs: 5
  cycles_per_epoch: 5
  updates_per_cycle: 40
  buffer_size: 200000
  her: {strategy: future, k: 4}
# Applied when JAX runs on a GPU (rpl_jax.config.ACCELERATOR); --set still wins.
accelerator:
  train.num_envs: 2048
  train.eval.envs: 256
  train.epochs: 25
  train.cycles_per_epoch: 1
  train.updates_per_cycle: 2000
  train.buffer_size: 2600000
  algo.batch_size: 1024
