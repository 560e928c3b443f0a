"""rpl_jax tasks seen through other libraries' interfaces (docs/interop.md).

- :mod:`rpl_jax.interop.brax`: every task as a ``brax.envs.Env`` (extra ``rpl_jax[brax]``).
- :mod:`rpl_jax.interop.gymnasium`: a ``gymnasium.vector.VectorEnv`` backed by the jitted
  MJX batch and a single-env ``gymnasium.Env`` (extra ``rpl_jax[gymnasium]``).

This module imports neither library: it holds the goal-observation layout the adapters share.

Flat goal observations: where an adapter needs one vector (brax), a goal task's observation
dict is concatenated in :data:`GOAL_KEYS` order, ``[achieved_goal, desired_goal,
observation]``: the sorted-key order of a ``gymnasium.spaces.Dict``, so the vector equals
``gymnasium.spaces.flatten(space, obs)`` and gymnasium's ``FlattenObservation`` output on the
same observation (gymnasium-robotics' Fetch spaces flatten in this order too).
:func:`unflatten_goal_obs` inverts it, for HER users who need the goals back. This is not
:func:`envs.env.flatten_obs`, the policy input of rpl_jax's own learners
(``[observation, desired_goal]``, without the achieved goal).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import jax
import jax.numpy as jnp
import numpy as np

# Order of the flat goal observation (gymnasium's sorted Dict keys).
GOAL_KEYS = ("achieved_goal", "desired_goal", "observation")


def goal_sizes(spec: Mapping[str, tuple[int, ...]]) -> dict[str, int]:
    """``{key: size}`` in :data:`GOAL_KEYS` order from a task's ``observation_spec()``."""
    missing = [k for k in GOAL_KEYS if k not in spec]
    if missing:
        raise ValueError(f"not a goal observation spec (missing {missing}): {dict(spec)}")
    out = {}
    for k in GOAL_KEYS:
        shape = tuple(spec[k])
        if len(shape) != 1:
            raise ValueError(f"goal observation leaves must be vectors, {k!r} has shape {shape}")
        out[k] = int(shape[0])
    return out


def flatten_goal_obs(obs: Mapping[str, Any]) -> Any:
    """``[..., achieved_goal | desired_goal | observation]``: one vector per leading index.

    NumPy in, NumPy out; anything else goes through ``jax.numpy``."""
    parts = [obs[k] for k in GOAL_KEYS]
    xp = np if all(isinstance(p, np.ndarray) for p in parts) else jnp
    return xp.concatenate(parts, axis=-1)


def unflatten_goal_obs(flat: Any, spec: Mapping[str, tuple[int, ...]]) -> dict[str, Any]:
    """The inverse of :func:`flatten_goal_obs` for a task's ``observation_spec()``: slices the
    last axis back into ``{"achieved_goal", "desired_goal", "observation"}``."""
    sizes = goal_sizes(spec)
    total = sum(sizes.values())
    if flat.shape[-1] != total:
        raise ValueError(f"flat goal observation has {flat.shape[-1]} entries on its last axis, "
                         f"expected {total} ({sizes})")
    out, start = {}, 0
    for k, n in sizes.items():
        out[k] = flat[..., start:start + n]
        start += n
    return out


def step_ok(task: Any, data: Any, obs: Any, reward: Any) -> jax.Array:
    """Scalar bool: one env's step did not diverge, by the rule of ``envs.env.VecEnv``: the
    physics (``qpos`` / ``qvel`` of an ``mjx.Data``, else every float leaf of ``data``), the
    observation and the reward are finite, and the physics and observation within the task's
    ``divergence_bound`` in absolute value where it sets one."""
    physics = (data.qpos, data.qvel) if hasattr(data, "qpos") and hasattr(data, "qvel") else data
    ok = jnp.array(True)
    for x in jax.tree_util.tree_leaves((physics, obs, reward)):
        if jnp.issubdtype(x.dtype, jnp.inexact):
            ok = ok & jnp.all(jnp.isfinite(x))
    bound = float(getattr(task, "divergence_bound", math.inf))
    if math.isfinite(bound):
        for x in jax.tree_util.tree_leaves((physics, obs)):
            if jnp.issubdtype(x.dtype, jnp.inexact):
                ok = ok & jnp.all(jnp.abs(x) <= bound)
    return ok


__all__ = ["GOAL_KEYS", "goal_sizes", "flatten_goal_obs", "unflatten_goal_obs", "step_ok"]
