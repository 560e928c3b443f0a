"""What the residual does to the controller around the epoch its actor starts.

    PYTHONPATH=. python benchmarks/debug/rpl_dip.py [--config CONFIG] [--seed 2] [--epochs 6] [KEY=VALUE ...]

Trains one seed epoch by epoch and prints, after each epoch, the eval success, the critic's
mean Q, and on a fresh batch of eval states: the mean |deterministic residual| (in action
units, i.e. times ``algo.residual_scale``) and mean |controller action| per action dimension,
and the critic's action gradient dQ/da at the residual (its mean and mean |.|, in the
learner's units). With ``--buckets K`` it also prints, on the states of one deterministic
rollout taken after the first epoch (the controller's own episodes while the actor is frozen,
the same states every epoch), the mean |residual| per action dimension over each K-step window
of the episode: which phase of the task the residual moves. A consistent gradient sign on an
immature critic is what drives the residual away from the controller.
"""

from __future__ import annotations

import argparse

import jax
import numpy as np

import envs
from rpl_jax import config
from rpl_jax.residual import init_cstate
from rpl_jax.testing import reference
from rpl_jax.train import make_train, policy_input


def controller_actions(controller, obs) -> jax.Array:
    """The controller's action ``[B, A]`` on a batch of observations, each from its initial state."""
    n = jax.tree_util.tree_leaves(obs)[0].shape[0]
    keys = jax.random.split(jax.random.key(0), n)
    return jax.vmap(lambda o, c, k: controller.step(o, c, k)[0])(obs, init_cstate(controller, n), keys)


def residual_stats(trainer, controller, ts) -> dict:
    setup = trainer.setup
    obs = reference.eval_venv(setup).reset(jax.random.key(7)).obs
    base = controller_actions(controller, obs)
    x = policy_input(setup, ts.norm, ts.hp, obs)
    residual = setup.algo.act(ts.algo, x, jax.random.key(0), ts.hp, True)
    q1 = lambda xx, aa: setup.algo.q(ts.algo, xx[None], aa[None])[0, 0]  # noqa: E731
    grad = jax.vmap(jax.grad(q1, argnums=1))(x, residual)
    r3 = lambda a: np.round(np.asarray(a, np.float64), 3).tolist()  # noqa: E731
    acting = float(ts.hp.residual_scale) * np.abs(np.asarray(residual))  # in action units
    return {"mean_abs_residual": r3(np.mean(acting, 0)), "mean_abs_controller": r3(np.mean(np.abs(base), 0)),
            "mean_dq_da": r3(np.mean(grad, 0)), "mean_abs_dq_da": r3(np.mean(np.abs(grad), 0))}


def bucket_stats(trainer, ts, states: dict, k: int) -> list:
    """Mean |deterministic residual| per action dimension over each ``k``-step window of the
    stored rollout ``states`` (``{"obs", "valid"}``, leaves ``[N, T, ...]``)."""
    setup = trainer.setup
    n, t = states["valid"].shape
    flat = jax.tree_util.tree_map(lambda v: v.reshape((n * t,) + v.shape[2:]), states["obs"])
    x = policy_input(setup, ts.norm, ts.hp, flat)
    r = np.abs(np.asarray(setup.algo.act(ts.algo, x, jax.random.key(0), ts.hp, True))).reshape(n, t, -1)
    r = float(ts.hp.residual_scale) * r  # in action units (algo.residual_scale)
    valid = np.asarray(states["valid"])[..., None]
    out = []
    for lo in range(0, t, k):
        w = valid[:, lo:lo + k]
        out.append(np.round(np.sum(r[:, lo:lo + k] * w, (0, 1), dtype=np.float64) / max(float(np.sum(w)), 1.0), 3).tolist())
    return out


def rollout_states(trainer, controller, ts) -> dict:
    """One deterministic rollout of ``ts``'s policy on the eval envs: its observations and
    valid mask."""
    from rpl_jax.rollout import rollout
    from rpl_jax.train import make_policy

    setup = trainer.setup
    traj = jax.jit(lambda s, k: rollout(reference.eval_venv(setup), make_policy(setup, s, True), controller, k, setup.goal))(
        ts, jax.random.key(11))
    return {"obs": traj["step"]["obs"], "valid": traj["valid"]}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default="configs/fetch_push/rpl_ddpg_her.yaml")
    p.add_argument("--seed", type=int, default=2)
    p.add_argument("--epochs", type=int, default=6)
    p.add_argument("--buckets", type=int, default=0, help="also |residual| per K-step window of fixed rollout states")
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE")
    args = p.parse_args()
    cfg = config.load(args.config, args.overrides)
    env, controller = envs.make_with_controller(cfg.env.name, cfg.env.controller, **cfg.env.overrides)
    trainer = reference.one_run(make_train(cfg, env, controller))
    ts = trainer.init(jax.random.key(args.seed))
    states = None
    for epoch in range(args.epochs):
        ts, m = trainer.epoch(ts)
        shown = {k: round(float(m[k]), 4) for k in ("eval_success", "actor_on", "critic_loss", "q_mean")}
        stats = residual_stats(trainer, controller, ts)
        if args.buckets:
            if states is None:
                states = rollout_states(trainer, controller, ts)
            stats["abs_residual_by_window"] = bucket_stats(trainer, ts, states, args.buckets)
        print(epoch, shown, stats, flush=True)


if __name__ == "__main__":
    main()
