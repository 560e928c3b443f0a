"""Actor acceptance (``algo.accept_actor``): an epoch's actor update is kept only if the
deterministic evaluation that closes the epoch did not fall more than ``algo.accept_tol``
below the last accepted policy's; otherwise the actor side of the learner (actor, target
actor, their optimiser state, SAC's temperature, learned controller parameters) goes back to
the accepted one. The critic keeps what it learned. While the actor is frozen (burn-in) the
policy does not change, and its evaluations are averaged into the accepted estimate.

This gates the actor on the task's own measure instead of a proxy (the seed's burn-in watches
the critic loss): the post-burn-in dips of benchmarks/RESULTS.md were single epochs in which the
actor followed an immature critic. The price is the evaluation's noise (``train.num_eval_envs``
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
    """The last accepted policy side of the learner (``policy``: a dict of :data:`ACTOR_FIELDS`),
    its evaluation-success estimate ``success`` (NaN before the first evaluation) and how many
    evaluations of it are averaged there (``count``)."""

    policy: dict
    success: jax.Array
    count: jax.Array


def init_accepted(algo: Any) -> Accepted:
    return Accepted(policy={f: getattr(algo, f) for f in ACTOR_FIELDS},
                    success=jnp.asarray(jnp.nan, jnp.float32), count=jnp.zeros((), jnp.int32))


def accept_step(acc: Accepted, algo: Any, success: jax.Array, trained: jax.Array, tol: float):
    """After an epoch whose evaluation gave ``success``; ``trained``: whether the actor was on
    during it. Returns ``(accepted, algo, metrics)``; ``algo``'s policy side is the accepted one."""
    success = jnp.asarray(success, jnp.float32)
    first = jnp.isnan(acc.success)
    ok = first | (success >= acc.success - tol)
    accept = ~trained | ok
    policy = jax.tree_util.tree_map(lambda new, old: jnp.where(accept, new, old),
                                    {f: getattr(algo, f) for f in ACTOR_FIELDS}, acc.policy)
    # A frozen actor: one more evaluation of the same policy, averaged in. An accepted update:
    # a new policy, estimated by this evaluation alone. A rejected one: the estimate stays.
    mean = jnp.where(first, success, (jnp.nan_to_num(acc.success) * acc.count + success) / (acc.count + 1))
    est = jnp.where(trained, jnp.where(accept, success, acc.success), mean)
    count = jnp.where(trained, jnp.where(accept, 1, acc.count), acc.count + 1).astype(jnp.int32)
    metrics = {"actor_accepted": accept.astype(jnp.float32), "accepted_eval_success": est}
    return Accepted(policy=policy, success=est, count=count), algo.replace(**policy), metrics
