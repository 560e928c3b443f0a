# FetchReach (dense reward) with SAC + HER from scratch, sized for a CPU in a few minutes:
# ddpg.yaml with SAC (tests/test_train.py checks that it reaches 0.9 success). Departures from
# the Residual Policy Learning report's appendix A.2 for a short run: lr 1e-3, per-step polyak
# 0.95, and a small initial temperature (dense -d rewards are ~0.1 per step, so A.2's alpha 0.2
# would make the entropy bonus dominate the return). A.2's random warm-up, one epoch of it:
# it halves the env steps to 0.9 (benchmarks/NOTES.md, "A random warm-up").
base: ddpg.yaml
algo:
  name: sac
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  sac: {alpha_lr: 1.0e-3, init_alpha: 0.01, learn_alpha: true}
train:
  warmup_steps: 2000  # env steps per seed of uniformly random actions before the first update
