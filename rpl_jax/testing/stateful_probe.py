"""Stateful controllers on :class:`~rpl_jax.testing.probe_envs.PointGoal` (tests of residual
training and exported policies over a controller that carries state). Factories, so the env
registry can rebuild them by name (``"rpl_jax.testing.stateful_probe:sticky_point"``)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from envs.controller import Controller


def sticky_fn(obs, params, differentiable, cstate, key):
    """Sticky on the point: a P step to the goal, but with probability ``repeat_prob`` the
    previous step's action again (the first step of an episode is always fresh)."""
    del differentiable
    fresh = jnp.clip(params["gain"] * (obs["desired_goal"] - obs["observation"]), -1.0, 1.0)
    repeat = (jax.random.uniform(key) < params["repeat_prob"]) & (cstate["has_prev"] > 0)
    action = jnp.where(repeat, cstate["prev"], fresh)
    return action, {"prev": action, "has_prev": jnp.ones((), jnp.float32)}


def sticky_point(**kwargs) -> Controller:
    del kwargs
    init = lambda: {"prev": jnp.zeros((2,), jnp.float32), "has_prev": jnp.zeros((), jnp.float32)}  # noqa: E731
    return Controller("sticky_point", sticky_fn, {"gain": jnp.float32(5.0), "repeat_prob": jnp.float32(0.5)},
                      stateful=True, init_state_fn=init)


def count_fn(obs, params, differentiable, cstate, key):
    """Deterministic and stateful: the action depends on the step count it carries."""
    del params, differentiable, key
    action = 0.5 * jnp.tanh(obs["desired_goal"] - obs["observation"]) + 0.1 * jnp.sin(cstate["t"])
    return action, {"t": cstate["t"] + 1.0}


def count_point(**kwargs) -> Controller:
    del kwargs
    return Controller("count_point", count_fn, {}, stateful=True, init_state_fn=lambda: {"t": jnp.zeros((), jnp.float32)})
