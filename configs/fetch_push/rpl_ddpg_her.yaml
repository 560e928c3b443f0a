# RPL: DDPG + HER residual over FetchPush's 'imperfect' controller ("Residual Policy Learning"
# report, sections 4, 5.3.1; A.1). The README's quick start.
# The residual recipe (docs/residual_recipe.md) is what algo.residual means: the actor waits
# until the critic predicts the controller's return, an actor epoch is kept only while the
# critic does not overestimate it, and the residual moves an action by at most 0.3.
# A.1's learning rates, gamma and HER k; targets averaged every update (polyak 0.995; A.1's
# 0.95 once per cycle froze them with few, long cycles); TD targets clipped to the sparse
# return's range [-1/(1-gamma), 0]. The top level is sized for a CPU (minutes); `accelerator:`
# applies on a GPU (each new transition is replayed ~20 times, as in A.1).
# On a GPU one wide cycle per epoch (2,048 envs, 2,000 updates of 1,024): a GPU epoch is bound
# by its chained control steps, so few long rollouts beat many short ones.
env:
  name: FetchPush
  controller: imperfect
algo:
  name: ddpg
  hidden: 256
  depth: 3
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  batch_size: 256
  gamma: 0.98
  polyak: 0.995
  target_update: step  # A.1 averages once per cycle; with few, long cycles that freezes the targets
  target_min: -50.0  # -1 / (1 - gamma)
  target_max: 0.0
  action_l2: 1.0
  random_eps: 0.3
  noise_eps: 0.2
  residual: true
train:
  num_envs: 16
  num_eval_envs: 64
  epochs: 14
  cycles_per_epoch: 5
  updates_per_cycle: 40
  buffer_size: 200000
  her_strategy: future
  her_k: 4
# Applied when JAX runs on a GPU (rpl_jax.config.ACCELERATOR); --set still wins.
accelerator:
  train.num_envs: 2048
  train.num_eval_envs: 256
  train.epochs: 25
  train.cycles_per_epoch: 1
  train.updates_per_cycle: 2000
  train.buffer_size: 2600000
  algo.batch_size: 1024
