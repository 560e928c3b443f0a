"""Running mean/std observation normaliser (jit-safe, float32-safe), as in HER baselines.

Statistics are merged batch by batch with Chan's parallel Welford update (count, mean, M2),
which stays accurate in float32 where a running sum of squares would cancel
catastrophically. Observation and goal get separate statistics (see ``rpl_jax.train``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class RunningStats:
    """Per-feature statistics. ``count``: scalar; ``mean``, ``m2``: ``[dim]`` float32."""

    count: jax.Array
    mean: jax.Array
    m2: jax.Array

    @property
    def var(self) -> jax.Array:
        return self.m2 / jnp.maximum(self.count, 1.0)


def init_stats(dim: int) -> RunningStats:
    """Empty statistics for ``dim`` features (normalises as identity until updated)."""
    zeros = jnp.zeros((dim,), jnp.float32)
    return RunningStats(count=jnp.zeros((), jnp.float32), mean=zeros, m2=zeros)


def update_stats(stats: RunningStats, x: jax.Array, mask: jax.Array | None = None) -> RunningStats:
    """Merges samples ``x`` ``[..., dim]``; ``mask`` ``[...]`` (1 = keep) drops padding rows."""
    x = jnp.reshape(x, (-1, x.shape[-1])).astype(jnp.float32)
    w = jnp.ones(x.shape[:1], jnp.float32) if mask is None else jnp.reshape(mask, (-1,)).astype(jnp.float32)
    n_b = jnp.sum(w)
    safe_n_b = jnp.maximum(n_b, 1.0)
    mean_b = jnp.sum(w[:, None] * x, axis=0) / safe_n_b
    m2_b = jnp.sum(w[:, None] * jnp.square(x - mean_b), axis=0)
    n = stats.count + n_b
    safe_n = jnp.maximum(n, 1.0)
    delta = mean_b - stats.mean
    mean = stats.mean + delta * (n_b / safe_n)
    m2 = stats.m2 + m2_b + jnp.square(delta) * (stats.count * n_b / safe_n)
    return RunningStats(count=n, mean=mean, m2=m2)


def normalize(stats: RunningStats, x: jax.Array, clip: jax.Array | float = 5.0, eps: float = 0.01) -> jax.Array:
    """``clip((x - mean) / max(std, eps), -clip, clip)``; ``x``: ``[..., dim]``."""
    std = jnp.sqrt(jnp.maximum(stats.var, eps**2))
    return jnp.clip((x - stats.mean) / std, -clip, clip)
