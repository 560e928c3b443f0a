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
from rpl_jax.algos.common import residual_action, through_clip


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


def fresh_base(controller: Controller, obs: Any) -> jax.Array:
    """The controller's action ``[B, A]`` on a batch of raw observations, each from the
    controller's initial state (a stateless controller's action; a stateful one's fresh action)."""
    return next_base(controller, obs, None, jax.random.key(0))


def compose(
    controller: Controller | None,
    residual_fn: Callable[..., jax.Array],
    effective: bool = False,
    observe_base: bool = False,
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
      residual_fn: ``(obs [N, ...], key) -> residual [N, A]`` in [-1, 1]; with
        ``observe_base``, ``(obs, key, base [N, A]) -> residual``.
      effective: return the residual that acted, ``action - base`` (what the buffer stores
        with ``algo.effective_residual``), instead of the actor's.
      observe_base: the controller acts first and the residual sees its action
        (``algo.observe_base``); the step's record then also holds what replay needs.
      scale: ``algo.residual_scale`` (a float or a traced scalar): the env acts
        ``clip(f + scale * residual)``; an effective residual is ``(action - f) / scale``.

    Returns:
      ``policy(obs, cstate, key) -> (action [N, A], record, cstate)``. ``record`` is what the
      buffer stores as the step's action: the residual ``[N, A]``, or with ``observe_base`` a
      dict ``{"action": residual, "base": f [N, A], "next_cstate": controller state after the
      step}`` (``next_cstate`` only for a stateful controller).
    """
    if observe_base and controller is None:
        raise ValueError("observe_base needs a controller")

    def policy(obs: Any, cstate: Any, key: jax.Array):
        k_res, k_ctrl = jax.random.split(key)
        if controller is None:
            residual = residual_fn(obs, k_res)
            return residual_action(None, residual), residual, cstate
        keys = jax.random.split(k_ctrl, jax.tree_util.tree_leaves(obs)[0].shape[0])
        base, cstate = jax.vmap(lambda o, c, k: controller.step(o, c, k))(obs, cstate, keys)
        residual = residual_fn(obs, k_res, base) if observe_base else residual_fn(obs, k_res)
        action = residual_action(base, residual, scale)
        stored = through_clip(residual, base, scale) if effective else residual
        if observe_base:
            stored = {"action": stored, "base": base, **({"next_cstate": cstate} if controller.stateful else {})}
        return action, stored, cstate

    return policy


def next_base(controller: Controller, next_obs: Any, next_cstate: Any, key: jax.Array) -> jax.Array:
    """The controller's action ``[B, A]`` at a batch of (possibly relabelled) next observations,
    each from the stored state it would act from there (``next_cstate``; None for a stateless
    controller), with one key per row (a stochastic controller draws afresh)."""
    n = jax.tree_util.tree_leaves(next_obs)[0].shape[0]
    if next_cstate is None:
        next_cstate = init_cstate(controller, n)
    return jax.vmap(lambda o, c, k: controller.step(o, c, k)[0])(next_obs, next_cstate, jax.random.split(key, n))
