"""Helpers that shape how JAX traces a program, without changing what it computes."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp


def batched_like(tree: Any, key: jax.Array) -> Any:
    """``tree``, value for value, but batched wherever ``key`` is: a no-op outside a ``vmap``.

    Use it on the initial carry of a ``lax.scan`` that runs inside a vmap over runs. JAX's scan
    batching rule finds which carry leaves are batched by a fixpoint: it batches the whole body,
    promotes the leaves whose output came out batched, and batches the body again. A rollout's
    carry starts with leaves that do not depend on the run (the reset's constant MJX fields), so
    the body, MJX step and all, was batched twice. With every leaf batched from the start it is
    batched once (FetchPush RPL's epoch traced in 12.1 s instead of 16.2 s on a 2-core CPU).
    The results are the same, bit for bit (docs/performance.md, "The rollout's carry is batched
    once"): the scan broadcast those leaves on the run axis anyway.

    Each leaf passes through ``lax.select(p, x, x)`` with ``p`` computed from ``key``: exact for
    every dtype (no ``x + 0`` turning ``-0.0`` into ``0.0``), and XLA folds it away. Not
    ``jnp.where``, which returns an empty array as it is, unbatched (MJX's data has many).
    """
    bits = jax.random.key_data(key) if jnp.issubdtype(key.dtype, jax.dtypes.prng_key) else key
    first = jnp.ravel(bits)[0]
    p = first == first  # True; only its batching matters
    return jax.tree_util.tree_map(lambda x: jax.lax.select(jnp.broadcast_to(p, jnp.shape(x)), x, x), tree)
