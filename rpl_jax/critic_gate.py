"""The residual recipe's safety: the actor moves only as far as the critic stays right about it.

A residual actor climbs the critic's action gradient. Where the critic is wrong, that gradient
points anywhere, and one epoch of updates can move a good controller's actions far enough to
wreck it (benchmarks/RESULTS.md: the residual collapses at its start over FetchPush on the CPU
and FetchSlide everywhere). Two rules keep a run's policy safe:

1. **Gate**: the actor is frozen (the policy is the controller) until the critic predicts the
   return that the deterministic policy's evaluation episodes actually get. At every
   evaluation, per episode of ``L`` valid steps, with ``Q`` the critic (the minimum of its
   ensemble) at the stored step inputs and actions, each read step ``t`` compares::

       predicted_t = Q(s_t, a_t)
       seen_t      = sum_{t <= k < L-1} gamma^(k-t) r_k + gamma^(L-1-t) Q(s_{L-1}, a_{L-1})

   ``seen_t`` is the return to go from step ``t``, its tail past the horizon bootstrapped from
   the critic at the last step (training bootstraps through the time limit too, so this is
   what ``Q(s_t, a_t)`` estimates). The read steps are the first one and every step at least
   a horizon ``1 / (1 - gamma)`` before the last (:func:`read_steps`): a later step's return
   to go is mostly the critic's own bootstrap and would agree with it by construction, while
   a first state alone is one transition in an episode's worth of replay, where the critic has
   the least data. Episodes no longer than a horizon (Fetch's 50 steps at gamma 0.98) read
   their first step only. The gap is ``(mean predicted - mean seen) / mean |seen|`` over the
   evaluation's episodes (each episode the mean over its read steps), a bias test; the gate
   opens at the first evaluation whose ``|gap|`` is below :data:`GAP`.
2. **Guard**: after every epoch in which the actor trained, the epoch's actor is kept only if
   its evaluation is no worse than the reference by more than :data:`SUCCESS_DROP` in success
   and :data:`RETURN_DROP` (relative) in return. The reference is the controller's mean
   evaluation over the frozen epochs, raised to each kept epoch's evaluation when that is
   higher: the kept policy never falls more than the tolerance below the controller, and a
   later epoch is measured against the best kept one, so small losses cannot add up. A
   rejected epoch's actor side (actor, target actor, optimiser state, SAC's temperature,
   learned controller parameters) goes back to the last kept one. The critic keeps what it
   learned, including the rejected actor's exploring episodes, which show it where it was
   wrong.

The policy a run exports is the kept one. The gate reads the task's own value units and the
guard the evaluation the run makes anyway: no loss threshold to tune per task, no epoch count
that means one thing on a CPU and another on a GPU.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

GAP = 0.25
"""The largest relative gap (in magnitude) between the critic's prediction and the evaluation's
bootstrapped return at which the actor may start. Measured (docs/residual_recipe.md): a
calibrated critic over FetchPush stays 0.16-0.29 below the return it sees on a GPU."""

SUCCESS_DROP = 0.05
"""How far an actor epoch's evaluation success may fall below the reference and still be kept."""

RETURN_DROP = 0.05
"""How far an actor epoch's evaluation return may fall below the reference, as a share of the
reference's magnitude, and still be kept (the guard on tasks whose success saturates: the
screw cap's torque, the pusher's errors)."""

FROZEN_TARGET_SPEEDUP = 10
"""While the gate holds the actor frozen, every target update counts as this many: the target
networks average with ``polyak ** FROZEN_TARGET_SPEEDUP`` instead of ``polyak``. The critic then
evaluates one fixed policy, so its targets need not lag behind a moving actor, and the lag is
what sets the gate's wait: a return about ``1 / (1 - gamma)`` steps long takes many target time
constants to propagate (docs/residual_recipe.md, "The critic's warm-up")."""


def target_coef(polyak: jax.Array, actor_on: jax.Array) -> jax.Array:
    """The target networks' averaging coefficient: ``polyak`` once the actor trains,
    ``polyak ** FROZEN_TARGET_SPEEDUP`` while the gate holds it frozen."""
    return jnp.where(actor_on, polyak, polyak ** FROZEN_TARGET_SPEEDUP)


# AlgoState fields that make up the policy side (kept or restored together).
ACTOR_FIELDS = ("actor", "target_actor", "actor_opt", "log_alpha", "alpha_opt", "controller")


@struct.dataclass
class Gate:
    """``actor_on``: bool scalar; ``start_epoch``: int32, the first epoch with the actor
    training (-1 while frozen); ``gap``: the last evaluation's gap (NaN before one);
    ``kept``: the policy side of the last kept epoch (a dict of :data:`ACTOR_FIELDS`);
    ``kept_success``: its evaluation (NaN before one); ``ref_success``, ``ref_return``: the
    guard's reference (NaN before an evaluation); ``frozen_evals``: int32, the evaluations
    averaged into it while the actor was frozen."""

    actor_on: jax.Array
    start_epoch: jax.Array
    gap: jax.Array
    kept: Any
    kept_success: jax.Array
    ref_success: jax.Array
    ref_return: jax.Array
    frozen_evals: jax.Array


def policy_side(algo: Any) -> dict:
    return {f: getattr(algo, f) for f in ACTOR_FIELDS}


def init_gate(gated: bool, algo: Any) -> Gate:
    """A frozen actor when ``gated`` (residual training), else one training from epoch 0."""
    f32 = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
    return Gate(actor_on=jnp.asarray(not gated), start_epoch=jnp.asarray(-1 if gated else 0, jnp.int32),
                gap=f32(jnp.nan), kept=policy_side(algo), kept_success=f32(jnp.nan), ref_success=f32(jnp.nan),
                ref_return=f32(jnp.nan), frozen_evals=jnp.asarray(0, jnp.int32))


def read_steps(valid: jax.Array, gamma: jax.Array) -> jax.Array:
    """The steps ``[N, T]`` (0/1) at which the gate reads the critic: the first valid one, and
    every valid step ``t`` with ``t <= L - 1 - 1 / (1 - gamma)`` (``L`` the valid length), whose
    return to go spans at least a horizon of rewards before its bootstrap."""
    length = jnp.sum(valid, axis=1)
    t = jnp.arange(valid.shape[1], dtype=jnp.float32)
    horizon = 1.0 / (1.0 - gamma)
    early = t[None, :] <= (length - 1.0 - horizon)[:, None]
    return ((t[None, :] == 0) | early) & (valid > 0)


def returns_to_go(q: jax.Array, reward: jax.Array, valid: jax.Array, gamma: jax.Array) -> jax.Array:
    """``seen_t`` ``[N, T]`` of every step before the last valid one (the last valid step's is its
    own ``q``, the bootstrap; steps after it 0), by a backward recursion
    ``seen_t = r_t + gamma * seen_{t+1}``."""
    length = jnp.sum(valid, axis=1).astype(jnp.int32)

    def back(carry, x):
        t, r, qt = x
        value = jnp.where(t == length - 1, qt, jnp.where(t < length - 1, r + gamma * carry, 0.0))
        return value, value

    steps = jnp.arange(reward.shape[1])
    _, seen = jax.lax.scan(back, jnp.zeros(reward.shape[0], reward.dtype),
                           (steps, reward.T, q.T), reverse=True)
    return seen.T


def episode_values(q: jax.Array, reward: jax.Array, valid: jax.Array, gamma: jax.Array) -> dict:
    """Per episode ``[N]``, the means over its read steps (:func:`read_steps`):
    ``critic_value`` (the critic's ``q``), ``seen_value`` (the bootstrapped return to go above)
    and its magnitude ``abs_seen_value``, from the critic at every step ``q``, the rewards and
    the valid mask ``[N, T]``. An episode with no valid step (its physics diverged at once)
    gives 0s."""
    read = read_steps(valid, gamma)
    seen = returns_to_go(q, reward, valid, gamma)
    count = jnp.maximum(jnp.sum(read, axis=1), 1).astype(q.dtype)
    mean = lambda x: jnp.sum(jnp.where(read, x, 0.0), axis=1) / count  # noqa: E731  (unread steps never count)
    return {"critic_value": mean(q), "seen_value": mean(seen), "abs_seen_value": mean(jnp.abs(seen))}


def gap(metrics: dict) -> jax.Array:
    """The signed relative gap of an evaluation's means (``eval_critic_value``,
    ``eval_seen_value``, ``eval_abs_seen_value``); NaN on an epoch without evaluation."""
    scale = jnp.maximum(metrics["eval_abs_seen_value"], 1e-6)
    return (metrics["eval_critic_value"] - metrics["eval_seen_value"]) / scale


def holds(success: jax.Array, ret: jax.Array, ref_success: jax.Array, ref_return: jax.Array) -> jax.Array:
    """Whether an evaluation (``success``, ``ret``) is within the guard's tolerance of the
    reference. A NaN on either side (no evaluation, no reference yet) holds."""
    low_success = success < ref_success - SUCCESS_DROP
    low_return = ret < ref_return - RETURN_DROP * jnp.abs(ref_return)
    return ~(low_success | low_return)


def gate_step(gate: Gate, algo: Any, gap_now: jax.Array, success: jax.Array, ret: jax.Array, epoch: jax.Array,
              guarded: bool = True):
    """After epoch ``epoch``, whose closing evaluation measured ``gap_now``, ``success`` and the
    return ``ret`` of ``algo``'s policy: the guard's verdict on the epoch's actor (if it
    trained; ``guarded`` False, from-scratch training, keeps every epoch), then the gate.
    Returns ``(gate, algo, metrics)``; ``algo``'s policy side is the kept one."""
    f32 = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
    trained = gate.actor_on & guarded
    keep = ~trained | holds(success, ret, gate.ref_success, gate.ref_return)
    side = jax.tree_util.tree_map(lambda new, old: jnp.where(keep, new, old), policy_side(algo), gate.kept)
    evaluated = ~jnp.isnan(success) & ~jnp.isnan(ret)
    kept_success = jnp.where(keep & evaluated, success, gate.kept_success)
    # The reference: the frozen epochs' running mean, then the best kept evaluation.
    frozen = ~gate.actor_on & evaluated
    n = gate.frozen_evals + frozen.astype(jnp.int32)
    mean = lambda ref, x: jnp.where(n == 1, x, ref + (x - ref) / jnp.maximum(n, 1))  # noqa: E731
    best = lambda ref, x: jnp.where(jnp.isnan(ref), x, jnp.maximum(ref, x))  # noqa: E731
    raise_ref = trained & keep & evaluated
    ref_success = jnp.where(frozen, mean(gate.ref_success, success),
                            jnp.where(raise_ref, best(gate.ref_success, success), gate.ref_success))
    ref_return = jnp.where(frozen, mean(gate.ref_return, ret),
                           jnp.where(raise_ref, best(gate.ref_return, ret), gate.ref_return))
    opens = ~gate.actor_on & (jnp.abs(gap_now) < GAP)
    new = Gate(actor_on=gate.actor_on | opens,
               start_epoch=jnp.where(opens, epoch + 1, gate.start_epoch).astype(jnp.int32),
               gap=f32(gap_now), kept=side, kept_success=f32(kept_success), ref_success=f32(ref_success),
               ref_return=f32(ref_return), frozen_evals=n)
    metrics = {"actor_kept": keep.astype(jnp.float32), "kept_eval_success": new.kept_success}
    return new, algo.replace(**side), metrics
