"""Replay split into independent shards, so that data-parallel training never moves replay data.

A :class:`ShardedBuffer` is ``shards`` :class:`~rpl_jax.buffer.EpisodeBuffer` rings side by
side: every leaf of its state carries a leading shard axis (storage
``[shards, capacity / shards, T, ...]``, ``length`` ``[shards, capacity / shards]``, ``pos``
and ``size`` ``[shards]``), and each function is the one-ring function vmapped over it.

- insert: envs ``[i * n, (i + 1) * n)`` (``n = num_envs / shards``) go to shard ``i``, which
  writes them exactly as one ring does (in order, wrapping, dropping length-0 episodes);
- sampling: shard ``i`` draws ``batch_size / shards`` transitions from its own slots (with HER,
  the goals too: a goal still comes from the sampled episode), and the batch is the shards'
  draws in shard order.

Placed over a device mesh (:mod:`rpl_jax.sharding`) with the shard axis split over the
devices, device ``d`` holds the shards fed by its own envs, so inserting, sampling and
relabelling stay on the device. As mathematics, the shards change one thing against a single
ring: every batch takes the same number of transitions from each shard (stratified) instead of
drawing all of them from the union. With no episode dropped, every shard holds the same
number of episodes, so each sampled transition still comes from a stored episode picked
uniformly, as from one ring.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp

from envs.validation import check_positive_int
from rpl_jax.buffer import BufferState, EpisodeBuffer, make_episode_buffer

# draw(ring, ring_state, key, batch_size) -> transitions, leaves [batch_size, ...]
Draw = Callable[[EpisodeBuffer, BufferState, jax.Array, int], Any]


def _split(x: jax.Array, shards: int) -> jax.Array:
    return jnp.reshape(x, (shards, x.shape[0] // shards) + x.shape[1:])


def _merge(x: jax.Array) -> jax.Array:
    return jnp.reshape(x, (x.shape[0] * x.shape[1],) + x.shape[2:])


@dataclasses.dataclass(frozen=True)
class ShardedBuffer:
    """``shards`` rings of one shape (``ring``); build it with :func:`make_sharded_buffer`."""

    ring: EpisodeBuffer
    shards: int

    @property
    def capacity(self) -> int:
        """Episodes kept, all shards together."""
        return self.shards * self.ring.capacity

    @property
    def episode_length(self) -> int:
        return self.ring.episode_length

    @property
    def insert_size(self) -> int:
        return self.shards * self.ring.insert_size

    def init(self, example_step: Any) -> BufferState:
        """Zeroed storage, leaves ``[shards, ...]`` of :meth:`EpisodeBuffer.init`'s."""
        return jax.vmap(lambda _: self.ring.init(example_step))(jnp.arange(self.shards))

    def nbytes(self, example_step: Any) -> int:
        return self.shards * self.ring.nbytes(example_step)

    def insert(self, state: BufferState, episodes: Any, lengths: jax.Array) -> BufferState:
        """Writes ``insert_size`` episodes (leaves ``[insert_size, T, ...]``, ``lengths``
        ``[insert_size]``), each block of ``insert_size / shards`` into its own shard."""
        if tuple(lengths.shape) != (self.insert_size,):
            raise ValueError(f"lengths has shape {lengths.shape}, expected {(self.insert_size,)}")
        split = jax.tree_util.tree_map(lambda x: _split(x, self.shards), (episodes, lengths))
        return jax.vmap(self.ring.insert)(state, *split)

    def draw(self, state: BufferState, key: jax.Array, batch_size: int, draw: Draw) -> Any:
        """``draw`` run on every shard for ``batch_size / shards`` transitions with its own key;
        the results concatenated in shard order: leaves ``[batch_size, ...]``."""
        if batch_size % self.shards:
            raise ValueError(f"batch_size {batch_size} is not divisible by the replay shard count {self.shards}")
        keys = jax.random.split(key, self.shards)
        per_shard = jax.vmap(lambda s, k: draw(self.ring, s, k, batch_size // self.shards))(state, keys)
        return jax.tree_util.tree_map(_merge, per_shard)

    def sample(self, state: BufferState, key: jax.Array, batch_size: int) -> Any:
        """Transition-level sampling (non-goal tasks): leaves ``[batch_size, ...]``."""
        return self.draw(state, key, batch_size, lambda ring, s, k, n: ring.sample(s, k, n))


def draw_batch(buffer: EpisodeBuffer | ShardedBuffer, state: BufferState, key: jax.Array, batch_size: int,
               draw: Draw) -> Any:
    """``draw`` on a single ring, or on every shard of a :class:`ShardedBuffer`."""
    if isinstance(buffer, ShardedBuffer):
        return buffer.draw(state, key, batch_size, draw)
    return draw(buffer, state, key, batch_size)


def make_sharded_buffer(capacity_episodes: int, episode_length: int, insert_size: int,
                        shards: int) -> EpisodeBuffer | ShardedBuffer:
    """One :class:`EpisodeBuffer` when ``shards`` is 1 (exactly the unsharded buffer), else
    ``shards`` rings of ``capacity_episodes // shards`` slots, each written
    ``insert_size / shards`` episodes per insert."""
    check_positive_int("shards", shards)
    if shards == 1:
        return make_episode_buffer(capacity_episodes, episode_length, insert_size)
    check_positive_int("insert_size", insert_size)
    if insert_size % shards:
        raise ValueError(f"insert_size {insert_size} (num_envs) is not divisible by the replay shard count {shards}")
    per_shard = capacity_episodes // shards
    if per_shard < insert_size // shards:
        raise ValueError(
            f"capacity_episodes {capacity_episodes} over {shards} shards holds {per_shard} episodes per shard, "
            f"fewer than the {insert_size // shards} inserted into each; raise the buffer size"
        )
    return ShardedBuffer(make_episode_buffer(per_shard, episode_length, insert_size // shards), shards)
