"""What the residual does to the controller around the end of burn-in.

    PYTHONPATH=. python benchmarks/debug/rpl_dip.py [--config CONFIG] [--seed 2] [--epochs 6] [KEY=VALUE ...]

Trains one seed epoch by epoch and prints, after each epoch, the eval success, the critic's
mean Q, and on a fresh batch of eval states: the mean |deterministic residual| and mean
|controller action| per action dimension, and the critic's action gradient dQ/da at the
residual (its mean and mean |.|). A consistent gradient sign on an immature critic is what
drives the residual away from the controller (benchmarks/RESULTS.md, FetchPush RPL on the CPU).
"""

from __future__ import annotations

import argparse

import jax
import numpy as np

import envs
from rpl_jax import config
from rpl_jax.residual import fresh_base
from rpl_jax.train import make_train, policy_input


def residual_stats(trainer, controller, ts) -> dict:
    setup = trainer.setup
    obs = setup.eval_venv.reset(jax.random.key(7)).obs
    x = policy_input(setup, ts.norm, ts.hp, obs)
    residual = setup.algo.act(ts.algo, x, jax.random.key(0), ts.hp, True)
    base = fresh_base(controller, obs)
    q1 = lambda xx, aa: setup.algo.q(ts.algo, xx[None], aa[None])[0, 0]  # noqa: E731
    grad = jax.vmap(jax.grad(q1, argnums=1))(x, residual)
    r3 = lambda a: np.round(np.asarray(a), 3).tolist()  # noqa: E731
    return {"mean_abs_residual": r3(np.mean(np.abs(residual), 0)), "mean_abs_controller": r3(np.mean(np.abs(base), 0)),
            "mean_dq_da": r3(np.mean(grad, 0)), "mean_abs_dq_da": r3(np.mean(np.abs(grad), 0))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default="configs/fetch_push/rpl_ddpg_her.yaml")
    p.add_argument("--seed", type=int, default=2)
    p.add_argument("--epochs", type=int, default=6)
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE")
    args = p.parse_args()
    cfg = config.load(args.config, args.overrides)
    env, controller = envs.make_with_controller(cfg.env.name, cfg.env.controller, **cfg.env.overrides)
    trainer = make_train(cfg, env, controller)
    ts = trainer.init(jax.random.key(args.seed))
    for epoch in range(args.epochs):
        ts, m = trainer.epoch(ts)
        shown = {k: round(float(m[k]), 4) for k in ("eval_success", "actor_on", "critic_loss", "q_mean")}
        print(epoch, shown, residual_stats(trainer, controller, ts), flush=True)


if __name__ == "__main__":
    main()
