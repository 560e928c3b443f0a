"""Where a training epoch's program can stop the host on a GPU: its ``cond`` and ``while`` ops.

    JAX_PLATFORMS=cpu python benchmarks/debug/control_flow.py configs/fetch_push/rpl_ddpg_her.yaml [--set KEY=VALUE ...]

On a GPU, XLA's conditional copies its predicate to the host and waits for the stream to drain;
so does every iteration of a while loop whose trip count XLA cannot prove (``lax.scan`` and
static ``fori_loop`` are not such loops; ``lax.while_loop`` is). See docs/performance.md, "No host
round trip per update". This traces one epoch (nothing is compiled or run) at toy sizes, once unbatched
(``train_epoch``) and once with two seeds vmapped (``train_runs_epoch``), and prints each
``cond`` / ``while`` with where it is traced from and how often it appears in the program: a
``cond`` that a batched predicate turned into a select is not listed, since it is none.
"""

from __future__ import annotations

import argparse
import collections

import jax
import jax.numpy as jnp

import envs
from rpl_jax import config
from rpl_jax.testing import reference
from rpl_jax.testing.jaxprs import equations
from rpl_jax.train import make_train, train_epoch, train_runs_epoch

TOY = ["train.num_envs=8", "train.eval.envs=4", "train.cycles_per_epoch=1", "train.updates_per_cycle=2",
       "train.buffer_size=20000"]


def _where(eqn) -> str:
    try:
        from jax._src import source_info_util  # private: a debugging aid may read it

        return source_info_util.summarize(eqn.source_info)
    except Exception:  # noqa: BLE001 (any JAX version: fall back to the raw record)
        return str(eqn.source_info)


def control_flow(jaxpr) -> collections.Counter:
    """``{(primitive, traced from): count}`` for every ``cond`` and ``while`` in ``jaxpr``."""
    return collections.Counter((eqn.primitive.name, _where(eqn)) for eqn in equations(jaxpr)
                               if eqn.primitive.name in ("cond", "while"))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("config")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="config overrides, after the toy sizes")
    args = p.parse_args()
    cfg = config.load(args.config, TOY + list(args.set))
    env, ctrl = envs.make_with_controller(cfg.env.name, cfg.env.controller, **cfg.env.overrides)
    trainer = make_train(cfg, env, ctrl if cfg.algo.residual else None)
    one = jax.eval_shape(lambda: reference.one_run(trainer).init(jax.random.key(0)))
    runs = jax.eval_shape(lambda: trainer.init(jnp.arange(2)))
    unbatched = control_flow(jax.make_jaxpr(lambda s: train_epoch(trainer.setup, s))(one))
    vmapped = control_flow(jax.make_jaxpr(lambda s: train_runs_epoch(trainer.setup, s))(runs))
    print("| op | unbatched epoch | two seeds vmapped | traced from |")
    print("| --- | --- | --- | --- |")
    for key in sorted(set(unbatched) | set(vmapped)):
        print(f"| {key[0]} | {unbatched.get(key, 0)} | {vmapped.get(key, 0)} | `{key[1]}` |")


if __name__ == "__main__":
    main()
