"""Episode-structured replay buffer: pure functions over a ``flax.struct`` state.

Storage is ``[capacity, T, ...]`` for every leaf of a transition pytree, so HER can draw a
future index inside the same episode. A whole batch of episodes is written at once (one
scatter over the episode axis, wrapping around the ring); an episode's slot is replaced
atomically, so a sampled episode is always complete and never half-overwritten.
``length[e]`` is the number of valid steps of slot ``e`` (0 = never written; shorter than T
when the episode terminated early). Sampling draws only from written slots and valid steps.
An inserted episode of length 0 (its physics diverged at the first step) is not stored, so
every written slot has at least one valid step.

The goal-conditioned collector (``rpl_jax.train``) stores, per step ``t``:
``obs`` (``observation``, ``achieved_goal``, ``desired_goal``), ``action``, ``reward``,
``terminated``, ``next_obs`` (``observation``, ``achieved_goal`` after step ``t``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from envs.validation import check_positive_int



def tree_nbytes(tree: Any) -> int:
    """Bytes of a pytree's leaves (arrays or ``jax.ShapeDtypeStruct``), from shapes and dtypes."""
    return sum(math.prod(x.shape) * jnp.dtype(x.dtype).itemsize for x in jax.tree_util.tree_leaves(tree))


@struct.dataclass
class BufferState:
    """``data``: transition pytree, leaves ``[capacity, T, ...]``; ``length``: ``[capacity]``
    int32 valid steps per slot; ``pos``: next slot to write; ``size``: written slots."""

    data: Any
    length: jax.Array
    pos: jax.Array
    size: jax.Array


@dataclasses.dataclass(frozen=True)
class EpisodeBuffer:
    """Static description of a buffer; build it with :func:`make_episode_buffer`."""

    capacity: int
    episode_length: int
    insert_size: int

    def init(self, example_step: Any) -> BufferState:
        """Zeroed storage shaped from ONE step of ONE env (leaves: arrays or
        ``jax.ShapeDtypeStruct`` ``[...]``)."""
        data = jax.tree_util.tree_map(
            lambda x: jnp.zeros((self.capacity, self.episode_length) + tuple(x.shape), x.dtype), example_step
        )
        return BufferState(
            data=data,
            length=jnp.zeros((self.capacity,), jnp.int32),
            pos=jnp.zeros((), jnp.int32),
            size=jnp.zeros((), jnp.int32),
        )

    def nbytes(self, example_step: Any) -> int:
        """Bytes of the storage, from shapes and dtypes alone."""
        return self.capacity * (self.episode_length * tree_nbytes(example_step) + 4)

    def insert(self, state: BufferState, episodes: Any, lengths: jax.Array) -> BufferState:
        """Writes the ``insert_size`` episodes (leaves ``[insert_size, T, ...]``, ``lengths``
        ``[insert_size]``) of non-zero length at ``pos`` in order, wrapping around and
        overwriting the oldest slots; episodes of length 0 are dropped."""
        n, t = self.insert_size, self.episode_length

        def check(stored, new):
            if new.shape != (n, t) + stored.shape[2:] or new.dtype != stored.dtype:
                raise ValueError(
                    f"episode leaf {new.shape} {new.dtype} does not match buffer "
                    f"{(n, t) + stored.shape[2:]} {stored.dtype}"
                )

        jax.tree_util.tree_map(check, state.data, episodes)
        if tuple(lengths.shape) != (n,):
            raise ValueError(f"lengths has shape {lengths.shape}, expected {(n,)}")
        keep = lengths > 0
        rank = jnp.cumsum(keep.astype(jnp.int32)) - 1
        # Dropped episodes get distinct out-of-range slots, which mode="drop" ignores.
        idx = jnp.where(keep, (state.pos + rank) % self.capacity, self.capacity + jnp.arange(n, dtype=jnp.int32))
        kept = rank[-1] + 1
        data = jax.tree_util.tree_map(
            lambda d, e: d.at[idx].set(e, unique_indices=True, mode="drop"), state.data, episodes
        )
        return BufferState(
            data=data,
            length=state.length.at[idx].set(lengths.astype(jnp.int32), unique_indices=True, mode="drop"),
            pos=(state.pos + kept) % self.capacity,
            size=jnp.minimum(state.size + kept, self.capacity),
        )

    def sample_indices(self, state: BufferState, key: jax.Array, batch_size: int):
        """Uniform written slot, then uniform valid step: ``(episode [B], t [B])`` int32.

        Equals uniform over transitions when all episodes have full length (HER baselines'
        sampler). Requires ``size > 0``: the training loop inserts before it samples.
        """
        k_e, k_t = jax.random.split(key)
        ep = jax.random.randint(k_e, (batch_size,), 0, jnp.maximum(state.size, 1))
        length = state.length[ep]
        t = jnp.floor(jax.random.uniform(k_t, (batch_size,)) * length).astype(jnp.int32)
        return ep, jnp.clip(t, 0, jnp.maximum(length - 1, 0))

    def gather(self, state: BufferState, ep: jax.Array, t: jax.Array) -> Any:
        """Transitions at ``(ep, t)``: leaves ``[B, ...]``."""
        return jax.tree_util.tree_map(lambda d: d[ep, t], state.data)

    def sample(self, state: BufferState, key: jax.Array, batch_size: int) -> Any:
        """Transition-level sampling (non-goal tasks): leaves ``[batch_size, ...]``."""
        return self.gather(state, *self.sample_indices(state, key, batch_size))


def make_episode_buffer(capacity_episodes: int, episode_length: int, insert_size: int) -> EpisodeBuffer:
    """Validates the sizes and returns the buffer's pure functions.

    Args:
      capacity_episodes: slots in the ring (episodes kept).
      episode_length: T, steps stored per slot.
      insert_size: episodes written per :meth:`EpisodeBuffer.insert` (= num_envs).
    """
    check_positive_int("capacity_episodes", capacity_episodes)
    check_positive_int("episode_length", episode_length)
    check_positive_int("insert_size", insert_size)
    if insert_size > capacity_episodes:
        raise ValueError(
            f"insert_size ({insert_size} episodes per insert) exceeds capacity_episodes "
            f"({capacity_episodes}); raise the buffer size or lower num_envs"
        )
    return EpisodeBuffer(capacity_episodes, episode_length, insert_size)
