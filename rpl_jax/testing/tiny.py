"""Toy-sized training configs for CPU tests: one place for the sizes every learner test shares."""

from __future__ import annotations

from rpl_jax import config

TINY = ("algo.hidden=16", "algo.depth=2", "algo.batch_size=32", "train.num_envs=4", "train.num_eval_envs=4",
        "train.cycles_per_epoch=2", "train.updates_per_cycle=5", "train.buffer_size=400")


def _text(v) -> str:
    return str(v).lower() if isinstance(v, bool) else str(v)


def tiny_cfg(*overrides: str, **extra):
    """The default config at :data:`TINY` sizes, then ``overrides`` (``KEY=VALUE``), then ``extra``
    (dotted keys as keyword names via ``**{"algo.name": "td3"}``); later settings win. The env is
    not checked against the registry (tests pass their own env and controller)."""
    over = list(TINY) + list(overrides) + [f"{k}={_text(v)}" for k, v in extra.items()]
    return config.load(None, over, check_env=False)
