"""The training side of the residual: the batched policy the collection acts with, and the
controller's per-env state.

:func:`compose` makes ``clip(f(s) + scale * r, -1, 1)`` over N envs from the controller ``f``
(None from scratch) and the actor's residual function, and says what the buffer stores (the
residual: the controller is part of the env, Silver et al.'s view). The same policy of one env,
as one value to load and deploy: :class:`rpl_jax.policy.ResidualPolicy`.
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp

from envs.controller import Controller
from rpl_jax.algos.common import residual_action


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


def compose(
    controller: Controller | None,
    residual_fn: Callable[[Any, jax.Array], jax.Array],
    scale: Any = 1.0,
) -> Callable[[Any, Any, jax.Array], tuple[jax.Array, Any, Any]]:
    """A batched residual policy.

    The actor's last layer is zero-initialised, so its deterministic residual is exactly 0 at
    init (SAC: ``tanh(mean)``; its exploring one is the squashed Gaussian sample) and the
    policy acts as the controller, bit for bit. ``scale`` is ``algo.residual_scale``: the
    residual is in the learner's units, and what the buffer stores is too. From scratch
    (``controller`` None) the actor's output is the action (``clip(0 + r) = r`` in [-1, 1]).

    Args:
      controller: base policy for one env (vmapped here), or None for from-scratch.
      residual_fn: ``(obs [N, ...], key) -> residual [N, A]`` in [-1, 1].
      scale: ``algo.residual_scale`` (a float or a traced scalar): the env acts
        ``clip(f + scale * residual)``.

    Returns:
      ``policy(obs, cstate, key) -> (action [N, A], residual [N, A], cstate)``; the residual
      is what the buffer stores as the step's action.
    """

    def policy(obs: Any, cstate: Any, key: jax.Array):
        k_res, k_ctrl = jax.random.split(key)
        if controller is None:
            residual = residual_fn(obs, k_res)
            return residual_action(None, residual), residual, cstate
        keys = jax.random.split(k_ctrl, jax.tree_util.tree_leaves(obs)[0].shape[0])
        base, cstate = jax.vmap(lambda o, c, k: controller.step(o, c, k))(obs, cstate, keys)
        residual = residual_fn(obs, k_res)
        return residual_action(base, residual, scale), residual, cstate

    return policy
