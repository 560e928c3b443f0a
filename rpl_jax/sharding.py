"""Data-parallel training over several devices, on one host or many, with ``jax.sharding``.

One mechanism, GSPMD: the epoch of :mod:`rpl_jax.train` is the same jitted program on any
number of devices. On N > 1 devices its state is placed with :class:`NamedSharding` over a 1-D
:class:`Mesh` of axis :data:`AXIS`, and ``with_sharding_constraint`` pins the batch axes inside
the epoch, so that XLA partitions the work by batch and inserts every collective itself:

- split over the devices: the env batch (training and evaluation envs: physics, controller,
  policy forward), the replay storage along its shard axis (:mod:`rpl_jax.sharded_buffer`) and
  each sampled update batch (the MLP forward and backward passes);
- replicated: parameters, target networks, optimiser states, normaliser statistics, critic
  gate, coefficients, PRNG key, counters and the metrics.

The losses are means over the batch, so each device's gradient is a partial sum that XLA
all-reduces before the (replicated) optimiser step; normaliser statistics and metrics are
reduced the same way. Random numbers do not depend on the layout (``jax_threefry_partitionable``
is on), so N devices compute the mathematics of one, up to the order of floating-point sums.

The replay buffer is the one place where a single ring would make devices exchange data: an
insert writes all envs' episodes at one ring position, and sampling draws from every slot. So
the replay is ``train.replay_shards`` rings (one per device unless set), each fed by its own
block of envs and giving its share of every batch, and device ``d`` holds the shards of its
envs: inserts, sampling and HER stay on the device. The shard count is part of the
mathematics, the device count is not: the same replay shards on 1 device or on any N that
divides them give the same results (tests/test_sharding.py measures how close).

One device (``train.devices: 1``, the default) has no mesh and no annotations: the program is
exactly the single-device one.

Several hosts: each host runs one process that calls ``jax.distributed.initialize()`` before
anything else touches JAX (``rpl-jax train --distributed``); ``jax.devices()`` then lists every
host's devices and ``train.devices: all`` spans them. Every process runs the same program on
the same config; each holds the envs and replay shards of its own devices.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from envs.env import Env, VecEnv

# Name of the mesh axis the batch axes are split over.
AXIS = "data"


def device_count(requested: int | str) -> int:
    """The number of devices ``train.devices`` asks for (``'all'``: every device, every host's)."""
    return jax.device_count() if requested == "all" else int(requested)


def layout_errors(cfg, devices: int, shards: int) -> list[str]:
    """Why ``cfg`` cannot run on ``devices`` devices with ``shards`` replay shards (empty if it can)."""
    from rpl_jax.config import divisibility_errors

    available = jax.device_count()
    if devices > available:
        return [f"train.devices: {devices} requested, but only {available} device(s) are visible "
                f"({jax.devices()[0].platform})"]
    return divisibility_errors(cfg, devices, shards)


@dataclasses.dataclass(frozen=True)
class Placement:
    """How a run is spread: ``mesh`` over the devices (None on one device) and the replay shards."""

    mesh: Mesh | None
    shards: int

    @property
    def devices(self) -> int:
        return 1 if self.mesh is None else int(self.mesh.size)

    def describe(self) -> str:
        kind = jax.devices()[0].device_kind
        hosts = f" on {jax.process_count()} hosts" if jax.process_count() > 1 else ""
        return f"{self.devices} x {kind}{hosts}, {self.shards} replay shard(s)"

    def split(self, seed_axis: bool = False) -> NamedSharding | None:
        """Leading (batch) axis split over the devices; with ``seed_axis``, the axis after it."""
        if self.mesh is None:
            return None
        return NamedSharding(self.mesh, PartitionSpec(None, AXIS) if seed_axis else PartitionSpec(AXIS))

    def replicated(self) -> NamedSharding | None:
        return None if self.mesh is None else NamedSharding(self.mesh, PartitionSpec())

    def constrain(self, tree: Any) -> Any:
        """Inside jit: every leaf of ``tree`` (leading axis = a batch axis) split over the
        devices along that axis. The identity on one device."""
        if self.mesh is None:
            return tree
        sharding = self.split()

        def one(x):
            return jax.lax.with_sharding_constraint(x, sharding) if getattr(x, "ndim", 0) else x

        return jax.tree_util.tree_map(one, tree)

    def vec_env(self, env: Env, num_envs: int) -> VecEnv:
        """``VecEnv(env, num_envs)``, its states constrained to the layout on several devices."""
        return VecEnv(env, num_envs) if self.mesh is None else ShardedVecEnv(env, num_envs, self)


def make_placement(devices: int, shards: int) -> Placement:
    """A mesh over the first ``devices`` of ``jax.devices()`` (none for one device)."""
    if devices == 1:
        return Placement(None, shards)
    return Placement(Mesh(np.asarray(jax.devices()[:devices]), (AXIS,)), shards)


class ShardedVecEnv(VecEnv):
    """A :class:`VecEnv` whose states (leaves ``[num_envs, ...]``) are split over the devices."""

    def __init__(self, env: Env, num_envs: int, placement: Placement):
        super().__init__(env, num_envs)
        self.placement = placement

    def reset(self, key: jax.Array):
        return self.placement.constrain(super().reset(key))

    def step(self, state, action: jax.Array):
        return self.placement.constrain(super().step(self.placement.constrain(state), action))


def put(tree: Any, shardings: Any) -> Any:
    """``jax.device_put(tree, shardings)`` (``shardings`` a prefix of ``tree``) that also
    places host values onto devices of several hosts: every process passes the same values
    (e.g. read from one checkpoint) and keeps the parts its own devices hold."""
    if jax.process_count() == 1:
        return jax.device_put(tree, shardings)

    def one(x, sharding):
        if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key):
            return jax.random.wrap_key_data(one(jax.random.key_data(x), sharding), impl=jax.random.key_impl(x))
        value = host_array(x)
        return jax.make_array_from_callback(value.shape, sharding, lambda index: value[index])

    return jax.tree_util.tree_map(lambda s, sub: jax.tree_util.tree_map(lambda x: one(x, s), sub), shardings, tree)


def host_array(x: Any) -> Any:
    """A host copy of one leaf, also of an array spread over several hosts (replicated:
    this host's copy; split: gathered from every host, a collective all processes join)."""
    if isinstance(x, jax.Array) and not x.is_fully_addressable:
        if x.sharding.is_fully_replicated:
            return np.asarray(x.addressable_data(0))
        from jax.experimental import multihost_utils

        return np.asarray(multihost_utils.process_allgather(x, tiled=True))
    return np.asarray(x)


def fetch(tree: Any) -> Any:
    """``jax.device_get`` that also works on arrays spread over several hosts (:func:`host_array`)."""
    return jax.tree_util.tree_map(host_array, tree)
