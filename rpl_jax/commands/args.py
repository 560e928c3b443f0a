"""Argument types and flags shared by the commands."""

from __future__ import annotations

import argparse
import math
import os


def positive_int_arg(text: str) -> int:
    """argparse ``type=`` for integers > 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer (> 0), got {value}")
    return value


def positive_float_arg(text: str) -> float:
    """argparse ``type=`` for finite numbers > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {value}")
    return value


# The estimate of a policy's success that `rollout` and `eval` share: the same episodes, envs at
# once and seed give the same figure (a standard error of ~0.016 at 1,000 episodes, p = 0.5).
EPISODES, NUM_ENVS = 1000, 256


def add_estimate_args(p) -> None:
    """``--episodes``, ``--num-envs`` and ``--seed`` of the commands that estimate success."""
    p.add_argument("--episodes", type=positive_int_arg, default=EPISODES,
                   help=f"episodes to score (default {EPISODES})")
    p.add_argument("--num-envs", type=positive_int_arg, default=NUM_ENVS,
                   help=f"episodes simulated at once (default {NUM_ENVS}, at most --episodes)")
    p.add_argument("--seed", type=int, default=0, help="PRNG seed of the episodes (default 0)")


def override_arg(text: str) -> tuple:
    """``--set KEY=VALUE``: the key and the YAML value."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    key, value = text.split("=", 1)
    from rpl_jax.config import yaml_value

    try:
        return key.strip(), yaml_value(value, f"--set {key.strip()}")
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def params_arg(text: str) -> dict:
    """``--params``: a YAML file's mapping, or an inline YAML mapping."""
    from rpl_jax.config import read_yaml, yaml_value

    if os.path.isfile(text):
        values = read_yaml(text)
    elif text.endswith((".yaml", ".yml")) or os.path.isdir(text):
        raise ValueError(f"--params {text}: no such file (a YAML file written by `rpl-jax tune --out`, or an inline "
                         "mapping such as '{push_gain: 0.3}')")
    else:
        values = yaml_value(text, "--params")
    if not isinstance(values, dict):
        raise ValueError(f"--params: expected a mapping of parameter names to numbers (or a YAML file of one), got {text!r}")
    return values
