"""Toy-sized training configs for CPU tests: one place for the sizes every learner test shares."""

from __future__ import annotations

import contextlib
import math

from rpl_jax import config, critic_gate

TINY = ("algo.hidden=16", "algo.depth=2", "algo.batch_size=32", "train.num_envs=4", "train.eval.envs=4",
        "train.cycles_per_epoch=2", "train.updates_per_cycle=5", "train.buffer_size=400")


def _text(v) -> str:
    return str(v).lower() if isinstance(v, bool) else str(v)


def tiny_cfg(*overrides: str, **extra):
    """The default config at :data:`TINY` sizes, then ``overrides`` (``KEY=VALUE``), then ``extra``
    (dotted keys as keyword names via ``**{"algo.name": "td3"}``); later settings win. The env is
    not checked against the registry (tests pass their own env and controller)."""
    over = list(TINY) + list(overrides) + [f"{k}={_text(v)}" for k, v in extra.items()]
    return config.load(None, over, check_env=False)


@contextlib.contextmanager
def unguarded():
    """The residual recipe's gate and guard switched off for what is traced inside: any finite
    critic gap opens the gate (``rpl_jax.critic_gate.GAP`` infinite) and every actor epoch is
    kept (the guard's tolerances infinite), so with :func:`actor_on` and
    ``algo.residual_scale=1.0`` a residual run is the classic RPL path."""
    names = ("GAP", "SUCCESS_DROP", "RETURN_DROP")
    old = {n: getattr(critic_gate, n) for n in names}
    for n in names:
        setattr(critic_gate, n, math.inf)
    try:
        yield
    finally:
        for n, v in old.items():
            setattr(critic_gate, n, v)


def actor_on(ts):
    """``ts`` with a residual run's gate open from epoch 0: its actor trains from the next epoch."""
    import jax.numpy as jnp

    return ts.replace(gate=ts.gate.replace(actor_on=jnp.asarray(True), start_epoch=jnp.zeros_like(ts.gate.start_epoch)))
