"""Actor acceptance (``algo.accept_actor``): an epoch's actor update is kept only if the
deterministic evaluation that closes the epoch is at least a reference less ``algo.accept_tol``;
otherwise the actor side of the learner (actor, target actor, their optimiser state, SAC's
temperature, learned controller parameters) goes back to the last accepted one. The critic
keeps what it learned.

The reference is the frozen policy's mean evaluation over the burn-in epochs: in residual mode
the controller's own success, the figure RPL must not lose. It is fixed once the actor starts,
so a run of small accepted drops cannot walk it down. Without burn-in epochs (the actor trains
from epoch 0) the reference is the last accepted policy's evaluation.

This gates the actor on the task's own measure, where the seed's burn-in watches a proxy (the
critic loss): the post-burn-in dips of benchmarks/RESULTS.md were epochs in which the actor
followed an immature critic. The price is the evaluation's noise (``train.num_eval_envs``
episodes per epoch) and that a rejected epoch's actor updates are lost.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

# AlgoState fields that make up the policy side (reverted together).
ACTOR_FIELDS = ("actor", "target_actor", "actor_opt", "log_alpha", "alpha_opt", "controller")


@struct.dataclass
class Accepted:
    """The last accepted policy side of the learner (``policy``: a dict of :data:`ACTOR_FIELDS`)
    and its evaluation ``success`` (NaN before the first); ``floor``: the mean evaluation of
    the frozen policy over ``frozen`` burn-in epochs (NaN while there were none)."""

    policy: dict
    success: jax.Array
    floor: jax.Array
    frozen: jax.Array


def init_accepted(algo: Any) -> Accepted:
    nan = jnp.asarray(jnp.nan, jnp.float32)
    return Accepted(policy={f: getattr(algo, f) for f in ACTOR_FIELDS}, success=nan, floor=nan,
                    frozen=jnp.zeros((), jnp.int32))


def accept_step(acc: Accepted, algo: Any, success: jax.Array, trained: jax.Array, tol: float):
    """After an epoch whose evaluation gave ``success``; ``trained``: whether the actor was on
    during it. Returns ``(accepted, algo, metrics)``; ``algo``'s policy side is the accepted one."""
    success = jnp.asarray(success, jnp.float32)
    reference = jnp.where(acc.frozen > 0, acc.floor, acc.success)
    ok = jnp.isnan(reference) | (success >= reference - tol)
    accept = ~trained | ok  # a frozen actor did not change: nothing to judge
    policy = jax.tree_util.tree_map(lambda new, old: jnp.where(accept, new, old),
                                    {f: getattr(algo, f) for f in ACTOR_FIELDS}, acc.policy)
    # A frozen epoch is one more evaluation of the same policy, averaged into the floor.
    mean = (jnp.nan_to_num(acc.floor) * acc.frozen + success) / (acc.frozen + 1)
    floor = jnp.where(trained, acc.floor, mean)
    frozen = jnp.where(trained, acc.frozen, acc.frozen + 1).astype(jnp.int32)
    last = jnp.where(accept, success, acc.success)
    metrics = {"actor_accepted": accept.astype(jnp.float32), "accepted_eval_success": last,
               "accept_reference": jnp.where(frozen > 0, floor, last)}
    return Accepted(policy=policy, success=last, floor=floor, frozen=frozen), algo.replace(**policy), metrics
