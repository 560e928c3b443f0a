"""The controller's per-env state over a batch of envs: its initial value and its restore
at episode ends. The policy that acts with it: :class:`rpl_jax.policy.ResidualPolicy`
(``act_envs`` for a batch, ``act`` for one env).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from envs.controller import Controller


def init_cstate(controller: Controller | None, num_envs: int) -> Any:
    """Per-env controller state, leaves ``[num_envs, ...]`` (``()`` for stateless / none)."""
    if controller is None:
        return ()
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (num_envs,) + jnp.shape(x)), controller.init_state())


def reset_cstate(controller: Controller | None, cstate: Any, episode_end: jax.Array) -> Any:
    """Restores the initial controller state where ``episode_end`` ``[N]`` is set."""
    if controller is None:
        return cstate
    fresh = init_cstate(controller, episode_end.shape[0])
    mask = episode_end > 0
    return jax.tree_util.tree_map(
        lambda f, c: jnp.where(jnp.reshape(mask, mask.shape + (1,) * (c.ndim - 1)), f, c), fresh, cstate
    )
