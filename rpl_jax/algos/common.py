"""The one learner interface shared by DDPG, TD3 and SAC, and their common pieces.

An :class:`Algo` is four pure functions over an :class:`AlgoState`. The training loop
(collector, buffer, normaliser, HER, burn-in) only ever calls these, so the three learners
differ in networks, losses and update step alone. Learning rates are applied by hand after
``optax.scale_by_adam`` so that they, like every coefficient in :class:`HParams`, are traced
values a sweep can vmap over.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import optax
from flax import struct


TASK_HPARAMS = ("target_min", "target_max")
"""The :class:`HParams` fields no config key sets: the TD-target clip, the value range of the
task's rewards (:func:`rpl_jax.train.value_range`)."""


@struct.dataclass
class HParams:
    """Traced scalar coefficients (float32 scalars; vmap a sweep over any of them): one field per
    traced config key, named by ``rpl_jax.config.HPARAM_NAMES`` and built by
    ``rpl_jax.config.hparams`` (tests/test_config_schema.py keeps the two equal), and the
    fields of :data:`TASK_HPARAMS`, which training sets from the task."""

    gamma: jax.Array
    polyak: jax.Array
    actor_lr: jax.Array
    critic_lr: jax.Array
    alpha_lr: jax.Array
    action_l2: jax.Array
    residual_scale: jax.Array
    random_eps: jax.Array
    noise_eps: jax.Array
    policy_noise: jax.Array
    noise_clip: jax.Array
    init_alpha: jax.Array
    target_entropy: jax.Array
    her_p: jax.Array
    obs_clip: jax.Array
    norm_clip: jax.Array
    controller_lr: jax.Array
    target_min: jax.Array
    target_max: jax.Array
    warmup_steps: jax.Array


@struct.dataclass
class Batch:
    """One update batch. ``x``/``next_x``: normalised policy inputs ``[B, x_dim]``;
    ``action``: ``[B, A]`` (the residual in residual mode); ``reward``, ``terminated``: ``[B]``."""

    x: jax.Array
    action: jax.Array
    reward: jax.Array
    terminated: jax.Array
    next_x: jax.Array


@struct.dataclass
class AlgoState:
    """Parameters, targets and optimiser states. Unused slots (SAC's target actor,
    DDPG/TD3's temperature, ``controller`` unless joint training) hold ``()``; ``controller``
    is a :class:`rpl_jax.controller_learning.ControllerState` when ``algo.train_controller``."""

    actor: Any
    critic: Any
    target_actor: Any
    target_critic: Any
    actor_opt: Any
    critic_opt: Any
    log_alpha: Any
    alpha_opt: Any
    step: jax.Array
    controller: Any = ()


class Algo(NamedTuple):
    """A learner.

    Attributes:
      name: ``ddpg`` | ``td3`` | ``sac``.
      init: ``(key, x_dim, hp) -> AlgoState``.
      act: ``(state, x [B, x_dim], key, hp, deterministic) -> action [B, A]`` in [-1, 1];
        exploration included when not deterministic. ``deterministic``: a Python bool, or a
        traced bool scalar (both actions from ONE forward pass, selected).
      act_rows: ``(state, x [B, x_dim], key, hp, explore_rows: int (static)) -> action [B, A]``
        from ONE forward pass of the actor over all ``B`` rows: the first ``explore_rows``
        explore exactly as ``act(state, x[:explore_rows], key, hp, False)`` would, the rest
        act deterministically (``train.eval.mode: ride``). Built by :func:`split_act`.
      update: ``(state, Batch, key, hp, actor_on: bool scalar) -> (state, metrics)``; one
        gradient step; the actor (and SAC's temperature) only moves where
        ``actor_gate(actor_on, state.step, policy_delay)``.
      q: ``(state, x, a) -> [num_critics, B]`` online Q-values.
      policy_delay: the actor moves every ``policy_delay`` updates (TD3; 1 otherwise).
    """

    name: str
    init: Callable[..., AlgoState]
    act: Callable[..., jax.Array]
    act_rows: Callable[..., jax.Array]
    update: Callable[..., tuple[AlgoState, dict]]
    q: Callable[..., jax.Array]
    policy_delay: int = 1


def split_act(forward: Callable, sample: Callable) -> tuple[Callable, Callable]:
    """``(act, act_rows)`` of an :class:`Algo` from its actor's forward pass ``forward(state, x)
    -> out`` (a pytree, rows on axis 0) and ``sample(out, key, hp, deterministic) -> action``,
    the exploration (or its absence) applied to that output. Every action comes from one
    forward pass: ``act`` with a traced ``deterministic`` samples both ways from it and
    selects (XLA's common-subexpression pass merged two identical passes on the CPU, but the
    lowered program no longer relies on it), and ``act_rows`` slices it, so
    a batch of exploring and deterministic rows costs one set of matmuls of one shape (each
    distinct shape is another kernel to autotune on a GPU)."""

    def act(state, x, key, hp, deterministic):
        out = forward(state, x)
        if isinstance(deterministic, bool):
            return sample(out, key, hp, deterministic)
        return jnp.where(deterministic, sample(out, key, hp, True), sample(out, key, hp, False))

    def act_rows(state, x, key, hp, explore_rows):
        out = forward(state, x)
        head = jax.tree_util.tree_map(lambda o: o[:explore_rows], out)
        tail = jax.tree_util.tree_map(lambda o: o[explore_rows:], out)
        return jnp.concatenate([sample(head, key, hp, False), sample(tail, key, hp, True)])

    return act, act_rows


def actor_gate(actor_on: jax.Array, step: jax.Array, policy_delay: int) -> jax.Array:
    """Whether the actor moves at the update of learner step ``step`` (before its increment):
    ``actor_on``, and with a delay only every ``policy_delay``-th step."""
    return actor_on if policy_delay == 1 else actor_on & (step % policy_delay == 0)


ADAM = optax.scale_by_adam()


def adam_step(params: Any, opt_state: Any, grads: Any, lr: jax.Array):
    """One Adam step with a traced learning rate: ``(params, opt_state)``."""
    updates, opt_state = ADAM.update(grads, opt_state, params)
    return optax.apply_updates(params, jax.tree_util.tree_map(lambda u: -lr * u, updates)), opt_state


def gated_adam_step(on: jax.Array, params: Any, opt_state: Any, grads: Any, lr: jax.Array):
    """``adam_step`` where ``on``, else params and optimiser state unchanged.

    A select, not a ``lax.cond``: inside the update scan of an unbatched run (one seed, not
    vmapped) a cond is a GPU conditional, which copies its predicate to the host and waits for
    the stream to drain at every update. The Adam step is elementwise and cheap; a seed-vmapped
    run turned the cond into this select anyway."""
    new_params, new_state = adam_step(params, opt_state, grads, lr)
    keep = lambda new, old: jnp.where(on, new, old)  # noqa: E731
    return jax.tree_util.tree_map(keep, new_params, params), jax.tree_util.tree_map(keep, new_state, opt_state)


def polyak(target: Any, online: Any, coef: jax.Array) -> Any:
    """``coef * target + (1 - coef) * online`` (Residual Policy Learning report, appendix A.1:
    coef 0.95)."""
    return jax.tree_util.tree_map(lambda t, o: coef * t + (1.0 - coef) * o, target, online)


def update_targets(state: AlgoState, coef: jax.Array) -> AlgoState:
    """Polyak-averages every target network present (SAC has no target actor)."""
    no_target_actor = state.target_actor == ()
    return state.replace(
        target_actor=() if no_target_actor else polyak(state.target_actor, state.actor, coef),
        target_critic=polyak(state.target_critic, state.critic, coef),
    )


def explore(key: jax.Array, action: jax.Array, hp: HParams) -> jax.Array:
    """Exploration of the Residual Policy Learning report, appendix A.1: Gaussian noise (scale
    ``noise_eps``), clip to [-1, 1], then a uniform random action with probability
    ``random_eps``, the same in every env."""
    k_noise, k_rand, k_mask = jax.random.split(key, 3)
    noisy = jnp.clip(action + hp.noise_eps * jax.random.normal(k_noise, action.shape), -1.0, 1.0)
    random = jax.random.uniform(k_rand, action.shape, minval=-1.0, maxval=1.0)
    use_random = jax.random.uniform(k_mask, action.shape[:-1] + (1,)) < hp.random_eps
    return jnp.where(use_random, random, noisy)


def residual_action(base: jax.Array | None, residual: jax.Array, scale: Any = 1.0) -> jax.Array:
    """The env action ``clip(base + scale * residual, -1, 1)`` of a learner's residual (in the
    learner's units, ``algo.residual_scale``); from scratch (``base`` None) the actor's output
    itself, ``clip(residual, -1, 1)``. The one place a residual meets the controller."""
    if base is None:
        return jnp.clip(residual, -1.0, 1.0)
    return jnp.clip(base + scale * residual, -1.0, 1.0)


def td_target(batch: Batch, next_value: jax.Array, hp: HParams) -> jax.Array:
    """``clip(r + gamma * (1 - terminated) * next_value, target_min, target_max)``: truncated
    steps bootstrap (their ``next_x`` is the final observation), terminated ones do not. The
    clip bounds are the task's value range, set by training (:func:`rpl_jax.train.value_range`;
    -inf / inf until then, and on an unbounded task, an exact identity)."""
    target = batch.reward + hp.gamma * (1.0 - batch.terminated) * next_value
    return jnp.clip(target, hp.target_min, hp.target_max)
