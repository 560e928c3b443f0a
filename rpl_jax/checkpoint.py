"""Full training-state checkpoints with orbax: atomic, asynchronous, exact to resume.

Layout: ``RUN_DIR/checkpoints/<epoch>/`` (one orbax step per save, ``epoch`` = epochs
completed; the last :data:`KEEP` are kept) with two items:

- ``state/``: the whole :class:`~rpl_jax.train.TrainState` of every seed as a nested mapping
  of arrays named by their pytree path (``algo/actor/params/Dense_0/kernel``, ``buffer/data/obs/
  observation``, ``key`` ...): parameters, target networks, optimiser states, SAC
  temperature, normaliser, replay storage with its lengths and indices, the critic gate and kept policy,
  traced coefficients, counters, and the PRNG keys as ``jax.random.key_data``.
- ``meta/`` (JSON): the resolved config, :func:`rpl_jax.config.static_hash`, the seeds, the
  epoch, every leaf's shape and dtype, and the CRC-32 of every array's bytes (:func:`digests`):
  a restore whose arrays differ from them is refused as damaged, naming the arrays, also where
  orbax decodes changed files without complaint.

Atomicity comes from orbax: a step is written to ``<epoch>.orbax-checkpoint-tmp-<time>/``
and renamed into place once complete, so a kill at any moment leaves the last renamed step
intact, and an unrenamed one is never listed nor restored. Saves are asynchronous: the arrays are copied to host memory first, so the
next (donating) epoch can run while the files are written; :meth:`Checkpointer.close` waits.
"""

from __future__ import annotations

import os
import zlib
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp

from rpl_jax import config as config_lib
from rpl_jax.config import Config
from rpl_jax.sharding import host_array

DIRNAME = "checkpoints"
KEEP = 2
FORMAT = 1
# Joint training's Adam steps phi in shares of each range (controller_params.to_unit); a
# checkpoint without this marker stepped in raw units and cannot resume a joint-training run.
CONTROLLER_STEPS = "unit"
# Config keys a resumed run may change (a longer run, other save intervals, other devices: the
# replay shard count they lead to is checked on its own, see Checkpointer.check).
RESUMABLE_KEYS = ("train.epochs", "train.checkpoint_every") + config_lib.PLACEMENT_KEYS


def _path_names(path) -> tuple[str, ...]:
    names = []
    for entry in path:
        for attr in ("name", "key", "idx"):
            if hasattr(entry, attr):
                names.append(str(getattr(entry, attr)))
                break
        else:
            raise TypeError(f"unsupported pytree path entry {entry!r}")
    return tuple(names)


def _is_key(x: Any) -> bool:
    return jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)


def leaves_by_path(tree: Any) -> dict[tuple[str, ...], Any]:
    """``{("algo", "actor", ...): leaf}`` in pytree order."""
    return {_path_names(p): x for p, x in jax.tree_util.tree_flatten_with_path(tree)[0]}


def to_host(tree: Any) -> dict:
    """A nested mapping of host (numpy) COPIES of every leaf; PRNG keys become key data.
    Copies, because the training loop donates the device arrays to the next epoch. Arrays
    spread over several hosts are gathered (:func:`rpl_jax.sharding.host_array`)."""
    nested: dict = {}
    for names, x in leaves_by_path(tree).items():
        node = nested
        for name in names[:-1]:
            node = node.setdefault(name, {})
        node[names[-1]] = np.array(host_array(jax.random.key_data(x) if _is_key(x) else x))
    return nested


def digests(nested: dict) -> dict[str, int]:
    """The CRC-32 of every array's bytes in a nested mapping (:func:`to_host`'s layout), by its
    ``/``-joined path: what a save records, so that a restore can tell an array whose files
    were changed since (a flipped bit inside a compressed chunk can decode to other values)."""
    out: dict[str, int] = {}

    def walk(node: Any, names: tuple[str, ...]) -> None:
        if isinstance(node, dict):
            for k in sorted(node):
                walk(node[k], names + (str(k),))
        else:
            a = np.ascontiguousarray(np.asarray(node)).reshape(-1)
            out["/".join(names)] = zlib.crc32(a.view(np.uint8)) if a.size else 0

    walk(nested, ())
    return out


def changed_arrays(nested: dict, recorded: dict[str, int] | None) -> list[str]:
    """The paths whose restored bytes differ from the digests a save ``recorded`` (none for a
    checkpoint written before digests were recorded)."""
    if not recorded:
        return []
    now = digests(nested)
    return sorted(k for k, v in recorded.items() if now.get(k) != v)


def _describe(tree: Any) -> dict[str, list]:
    return {"/".join(k): [list(v.shape), str(v.dtype)] for k, v in leaves_by_path(to_host_shapes(tree)).items()}


def to_host_shapes(tree: Any) -> Any:
    """Shapes and dtypes of :func:`to_host`'s leaves (keys as their key data)."""
    return jax.tree_util.tree_map(
        lambda x: jax.eval_shape(jax.random.key_data, x) if _is_key(x) else jax.ShapeDtypeStruct(x.shape, x.dtype),
        tree,
    )


def from_host(nested: dict, template: Any) -> Any:
    """Rebuilds a pytree shaped like ``template`` (arrays or ``ShapeDtypeStruct``) from
    :func:`to_host`'s mapping; shapes and dtypes must match, naming the first leaves that don't."""
    paths, treedef = jax.tree_util.tree_flatten_with_path(template)
    leaves, problems = [], []
    for path, t in paths:
        names = _path_names(path)
        node = nested
        for name in names:
            node = node.get(name) if isinstance(node, dict) else None
        want = jax.eval_shape(jax.random.key_data, t) if _is_key(t) else t
        label = "/".join(names)
        if node is None:
            problems.append(f"{label}: missing")
            leaves.append(None)
            continue
        if tuple(node.shape) != tuple(want.shape) or node.dtype != want.dtype:
            problems.append(f"{label}: {node.dtype}{list(node.shape)} saved, {want.dtype}{list(want.shape)} expected")
        value = jax.numpy.asarray(node)
        leaves.append(jax.random.wrap_key_data(value) if _is_key(t) else value)
    if problems:
        raise ValueError("checkpoint does not match this run's state:\n  " + "\n  ".join(problems[:10]))
    return jax.tree_util.tree_unflatten(treedef, leaves)


def config_differences(saved: dict, cfg: Config) -> list[str]:
    """``"key: saved -> now"`` for every config key that differs, except :data:`RESUMABLE_KEYS`;
    shape/structure keys are marked ``(static)``."""
    saved_flat = config_lib.flat(config_lib.from_dict(saved, check_env=False))
    static = set(config_lib.static_config(cfg))
    out = []
    for key, now in config_lib.flat(cfg).items():
        if key not in RESUMABLE_KEYS and saved_flat[key] != now:
            out.append(f"{key}: {saved_flat[key]!r} in the checkpoint, {now!r} now{' (static)' if key in static else ''}")
    return out


class NoCheckpoint(ValueError):
    """A run directory that holds no committed checkpoint (a run stopped before its first)."""


def damaged(directory: str, epoch: int, error: Exception) -> ValueError:
    """The one error for a committed checkpoint that cannot be read (files truncated or edited)."""
    first = (str(error).strip().splitlines() or [""])[0]
    return ValueError(f"checkpoint {epoch} in {directory} cannot be read ({type(error).__name__}: {first[:300]}); "
                      f"move {os.path.join(directory, str(epoch))} aside to resume from the checkpoint before it")


def latest_meta(run_dir: str) -> dict:
    """The metadata of a run's newest committed checkpoint (read only); :class:`NoCheckpoint`
    where there is none, one ``ValueError`` naming it where it cannot be read."""
    directory = os.path.abspath(os.path.join(run_dir, DIRNAME))
    if not os.path.isdir(directory):
        raise NoCheckpoint(f"{run_dir}: no {DIRNAME}/ directory to resume from")
    manager = ocp.CheckpointManager(directory, options=ocp.CheckpointManagerOptions(read_only=True))
    try:
        epoch = manager.latest_step()
        if epoch is None:
            raise NoCheckpoint(f"no committed checkpoint in {directory}")
        try:
            meta = manager.restore(epoch, args=ocp.args.Composite(meta=ocp.args.JsonRestore())).meta
        except Exception as e:  # noqa: BLE001 - orbax and json raise many kinds for a damaged file
            raise damaged(directory, epoch, e) from None
        if not isinstance(meta, dict) or "epoch" not in meta:
            raise damaged(directory, epoch, ValueError(f"its metadata is {type(meta).__name__} without an epoch"))
        return meta
    finally:
        manager.close()


def read_state(run_dir: str, epoch: int | None = None) -> tuple[dict, dict]:
    """``(state, meta)`` of a committed checkpoint (the newest by default) as saved: a nested
    mapping of numpy arrays (see :func:`to_host`) and the metadata (for inspection and tests)."""
    directory = os.path.abspath(os.path.join(run_dir, DIRNAME))
    manager = ocp.CheckpointManager(directory, options=ocp.CheckpointManagerOptions(read_only=True))
    try:
        epoch = manager.latest_step() if epoch is None else epoch
        if epoch is None:
            raise ValueError(f"no committed checkpoint in {directory}")
        args = ocp.args.Composite(state=ocp.args.StandardRestore(), meta=ocp.args.JsonRestore())
        restored = manager.restore(epoch, args=args)
        return restored.state, restored.meta
    finally:
        manager.close()


class Checkpointer:
    """Saves and restores a run's training state under ``RUN_DIR/checkpoints``.

    Args:
      run_dir: the run directory.
      cfg: the run's resolved config (stored with every save, checked on restore).
      seeds: the run's seeds (leading axis of the state).
      replay_shards: the run's replay shard count (``Setup.placement.shards``), which
        shapes the replay storage; a checkpoint restores on any devices with the same count.
    """

    def __init__(self, run_dir: str, cfg: Config, seeds: list[int], replay_shards: int = 1):
        self.directory = os.path.abspath(os.path.join(run_dir, DIRNAME))
        self.cfg = cfg
        self.seeds = [int(s) for s in seeds]
        self.replay_shards = int(replay_shards)
        options = ocp.CheckpointManagerOptions(
            preservation_policy=ocp.checkpoint_managers.LatestN(n=KEEP),
            create=True,
            cleanup_tmp_directories=True,
            enable_async_checkpointing=True,
        )
        self.manager = ocp.CheckpointManager(self.directory, options=options)

    def latest_epoch(self) -> int | None:
        """The epoch of the newest committed checkpoint, or None."""
        return self.manager.latest_step()

    def save(self, epoch: int, ts: Any) -> None:
        """Starts an asynchronous save of ``ts`` after ``epoch`` epochs (host copy first)."""
        meta = {
            "format": FORMAT,
            "epoch": int(epoch),
            "seeds": self.seeds,
            "replay_shards": self.replay_shards,
            "static_hash": config_lib.static_hash(self.cfg),
            "config": config_lib.to_nested(self.cfg),
            "leaves": _describe(ts),
            "controller_steps": CONTROLLER_STEPS,
        }
        host = to_host(ts)
        meta["digests"] = digests(host)
        args = ocp.args.Composite(state=ocp.args.StandardSave(host), meta=ocp.args.JsonSave(meta))
        self.manager.save(int(epoch), args=args, force=True)

    def read_meta(self, epoch: int) -> dict:
        return self.manager.restore(epoch, args=ocp.args.Composite(meta=ocp.args.JsonRestore())).meta

    def check(self, meta: dict) -> None:
        """Raises a ``ValueError`` naming every difference between this run and a checkpoint."""
        problems = []
        if meta.get("format") != FORMAT:
            problems.append(f"checkpoint format {meta.get('format')!r}, this version reads {FORMAT}")
        if meta.get("seeds") != self.seeds:
            problems.append(f"seeds: {meta.get('seeds')} in the checkpoint, {self.seeds} now (--seeds / train.seed)")
        if self.cfg.algo.train_controller and meta.get("controller_steps") != CONTROLLER_STEPS:
            problems.append("joint training: the checkpoint's controller optimiser stepped in raw parameter units "
                            "(written by an older rpl_jax); its Adam moments and algo.controller_lr mean something else now "
                            "(shares of each parameter's range): start a new run")
        saved_shards = meta.get("replay_shards", 1)  # checkpoints from before sharding: one ring
        if saved_shards != self.replay_shards:
            problems.append(f"replay shards: {saved_shards} in the checkpoint, {self.replay_shards} now; set "
                            f"train.replay_shards={saved_shards} (and train.devices to a divisor of it)")
        # The saved config re-read with today's defaults: an option added since (off by default,
        # the old behaviour) is no difference; the hash stored then did not cover it.
        retired = [k for k in config_lib.RETIRED
                   if k.split(".")[1] in (meta["config"].get(k.split(".")[0]) or {})]
        if retired:
            raise ValueError(f"cannot resume from {self.directory}: it was written before the residual recipe "
                             f"(its config names {', '.join(retired)}, and its state holds that version's burn-in "
                             "gate); start a new run")
        saved_cfg = config_lib.from_dict(meta["config"], check_env=False)
        if config_lib.static_hash(saved_cfg) != config_lib.static_hash(self.cfg):
            problems.append("static config hash differs (shapes or compiled structure changed)")
        problems += config_differences(meta["config"], self.cfg)
        if problems:
            raise ValueError(f"cannot resume from {self.directory}: the run differs from the checkpoint:\n  "
                             + "\n  ".join(problems))

    def restore(self, template: Any, hp: Any = None) -> tuple[Any, int]:
        """``(state, epoch)`` of the newest committed checkpoint, checked against this run
        (:meth:`check`) and shaped like ``template`` (e.g. ``jax.eval_shape`` of the init).

        ``hp``: this run's traced coefficients (the state's ``hp``, with its seed axis). A
        coefficient the checkpoint lacks (added to rpl_jax after it was written) is taken from
        ``hp``, with a warning: :meth:`check` has found the saved config, read with today's
        defaults, equal to this run's, and a new option's default is the old behaviour."""
        epoch = self.latest_epoch()
        if epoch is None:
            raise ValueError(f"no committed checkpoint in {self.directory}")
        meta = self.read_meta(epoch)
        self.check(meta)
        try:
            saved = self.manager.restore(epoch, args=ocp.args.Composite(state=ocp.args.StandardRestore()))
        except Exception as e:  # noqa: BLE001 - a truncated or edited array file: tensorstore, orbax, OS errors
            raise damaged(self.directory, epoch, e) from None
        state = dict(saved.state)
        changed = changed_arrays(state, meta.get("digests"))
        if changed:
            shown = ", ".join(changed[:4]) + (f" and {len(changed) - 4} more" if len(changed) > 4 else "")
            raise damaged(self.directory, epoch, ValueError(f"{len(changed)} array(s) differ from what was written: "
                                                            f"{shown}"))
        if hp is not None:
            now = to_host(hp)
            missing = sorted(set(now) - set(state.get("hp", {})))
            if missing:
                import warnings

                warnings.warn(f"{self.directory} (epoch {epoch}) predates the coefficient(s) "
                              f"{', '.join('hp/' + m for m in missing)}: resuming with this run's values "
                              f"({', '.join(f'{m}={now[m].ravel()[0]:g}' for m in missing)})", stacklevel=2)
                state["hp"] = {**state.get("hp", {}), **{m: now[m] for m in missing}}
        return from_host(state, template), epoch

    def close(self) -> None:
        """Waits for pending saves, then releases the manager."""
        self.manager.wait_until_finished()
        self.manager.close()
