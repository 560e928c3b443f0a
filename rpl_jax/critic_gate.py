"""The residual recipe's safety: the actor moves only as far as the critic stays right about it.

A residual actor climbs the critic's action gradient. Where the critic is wrong, that gradient
points anywhere, and one epoch of updates can move a good controller's actions far enough to
wreck it (benchmarks/RESULTS.md: the residual collapses at its start over FetchPush on the CPU
and FetchSlide everywhere). The one check used here is whether the critic predicts the return
that the deterministic policy's evaluation episodes actually get.

At every evaluation, per episode of ``L`` valid steps, with ``Q`` the critic (the minimum of
its ensemble) at the stored step inputs and actions:

    predicted = Q(s_0, a_0)
    seen      = sum_{t < L-1} gamma^t r_t + gamma^(L-1) Q(s_{L-1}, a_{L-1})

``seen`` is the episode's discounted return, its tail past the horizon bootstrapped from the
critic at the last step (training bootstraps through the time limit too, so this is what
``Q(s_0, a_0)`` estimates). The gap is ``(mean predicted - mean seen) / mean |seen|`` over the
evaluation's episodes: a bias test, not a per-episode one, so a stochastic outcome does not
count against the critic. Two rules use it, with one threshold, :data:`GAP`:

1. **Gate**: the actor is frozen (the policy is the controller) until the first evaluation
   whose ``|gap|`` is below ``GAP``: the critic knows the controller's value.
2. **Guard**: after every epoch in which the actor trained, the epoch's actor is kept only if
   the critic does not overestimate it, ``gap <= GAP``: an actor that exploited the critic's
   errors is the one whose predicted value exceeds what it got. A rejected epoch's actor side
   (actor, target actor, optimiser state, SAC's temperature, learned controller parameters)
   goes back to the last kept one. The critic keeps what it learned, including the rejected
   actor's exploring episodes, which show it where it was wrong.

The policy a run exports is the kept one. Both tests are in the task's own value units: no
loss threshold to tune per task, no epoch count that means one thing on a CPU and another on
a GPU.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

GAP = 0.25
"""The largest relative gap between the critic's prediction and the evaluation's bootstrapped
return: below it (in magnitude) the actor may start, above it (an overestimate) an actor epoch
is rejected. Measured (docs/residual_recipe.md): on the GPU, epochs that cost 0.2 success or
more showed gaps of 0.28-0.45 and epochs within 0.05 of the controller 0.03-0.18 (up to 0.37
in the CPU quick start, whose critic has seen far fewer updates), and a calibrated critic over
FetchPush stays about 0.2 below the return it sees."""

# AlgoState fields that make up the policy side (kept or restored together).
ACTOR_FIELDS = ("actor", "target_actor", "actor_opt", "log_alpha", "alpha_opt", "controller")


@struct.dataclass
class Gate:
    """``actor_on``: bool scalar; ``start_epoch``: int32, the first epoch with the actor
    training (-1 while frozen); ``gap``: the last evaluation's gap (NaN before one);
    ``kept``: the policy side of the last kept epoch (a dict of :data:`ACTOR_FIELDS`);
    ``kept_success``: its evaluation (NaN before one)."""

    actor_on: jax.Array
    start_epoch: jax.Array
    gap: jax.Array
    kept: Any
    kept_success: jax.Array


def policy_side(algo: Any) -> dict:
    return {f: getattr(algo, f) for f in ACTOR_FIELDS}


def init_gate(gated: bool, algo: Any) -> Gate:
    """A frozen actor when ``gated`` (residual training), else one training from epoch 0."""
    f32 = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
    return Gate(actor_on=jnp.asarray(not gated), start_epoch=jnp.asarray(-1 if gated else 0, jnp.int32),
                gap=f32(jnp.nan), kept=policy_side(algo), kept_success=f32(jnp.nan))


def episode_values(q_first: jax.Array, q_last: jax.Array, reward: jax.Array, valid: jax.Array,
                   gamma: jax.Array) -> dict:
    """Per episode ``[N]``: ``critic_value`` (``q_first``), ``seen_value`` (the bootstrapped
    discounted return above) and its magnitude ``abs_seen_value``, from the critic at the
    first and the last valid step (``q_first``, ``q_last`` ``[N]``), the rewards and the valid
    mask ``[N, T]``. An episode with no valid step (its physics diverged at once) gives 0s."""
    length = jnp.sum(valid, axis=1)
    last = jnp.maximum(length - 1, 0)
    t = jnp.arange(reward.shape[1], dtype=jnp.float32)
    before_last = (t[None, :] < last[:, None]) & (valid > 0)
    seen = jnp.sum(jnp.where(before_last, gamma ** t[None, :] * reward, 0.0), axis=1) + gamma ** last * q_last
    any_step = length > 0
    seen = jnp.where(any_step, seen, 0.0)
    return {"critic_value": jnp.where(any_step, q_first, 0.0), "seen_value": seen, "abs_seen_value": jnp.abs(seen)}


def gap(metrics: dict) -> jax.Array:
    """The signed relative gap of an evaluation's means (``eval_critic_value``,
    ``eval_seen_value``, ``eval_abs_seen_value``); NaN on an epoch without evaluation."""
    scale = jnp.maximum(metrics["eval_abs_seen_value"], 1e-6)
    return (metrics["eval_critic_value"] - metrics["eval_seen_value"]) / scale


def gate_step(gate: Gate, algo: Any, gap_now: jax.Array, success: jax.Array, epoch: jax.Array,
              guarded: bool = True):
    """After epoch ``epoch``, whose closing evaluation measured ``gap_now`` and ``success`` of
    ``algo``'s policy: the guard's verdict on the epoch's actor (if it trained; ``guarded``
    False, from-scratch training, keeps every epoch), then the gate. Returns ``(gate, algo,
    metrics)``; ``algo``'s policy side is the kept one."""
    trained = gate.actor_on & guarded
    keep = ~trained | ~(gap_now > GAP)  # a NaN gap (no evaluation) keeps
    side = jax.tree_util.tree_map(lambda new, old: jnp.where(keep, new, old), policy_side(algo), gate.kept)
    kept_success = jnp.where(keep & ~jnp.isnan(success), success, gate.kept_success)
    opens = ~gate.actor_on & (jnp.abs(gap_now) < GAP)
    new = Gate(actor_on=gate.actor_on | opens,
               start_epoch=jnp.where(opens, epoch + 1, gate.start_epoch).astype(jnp.int32),
               gap=jnp.asarray(gap_now, jnp.float32), kept=side,
               kept_success=jnp.asarray(kept_success, jnp.float32))
    metrics = {"actor_kept": keep.astype(jnp.float32), "kept_eval_success": new.kept_success}
    return new, algo.replace(**side), metrics
