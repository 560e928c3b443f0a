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

A damaged newest checkpoint is refused, naming it and the next-older intact one; with
``older=True`` (``train --resume-from-older``) the restore falls back to that one and moves the
damaged step aside to ``RUN_DIR/damaged_checkpoints/`` (orbax would otherwise skip every save
up to its epoch).

Atomicity comes from orbax: a step is written to ``<epoch>.orbax-checkpoint-tmp-<time>/``
and renamed into place once complete, so a kill at any moment leaves the last renamed step
intact, and an unrenamed one is never listed nor restored. Saves are asynchronous: the arrays are copied to host memory first, so the
next (donating) epoch can run while the files are written; :meth:`Checkpointer.close` waits.
"""

from __future__ import annotations

import logging
import os
import shutil
import sys
import zlib
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp

from rpl_jax import config as config_lib
from rpl_jax.config import Config
from rpl_jax.sharding import host_array

DIRNAME = "checkpoints"
# Where a damaged checkpoint that a resume fell back past is kept (train --resume-from-older).
DAMAGED_DIRNAME = "damaged_checkpoints"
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


def saved_config(saved: dict) -> dict:
    """A checkpoint's resolved config as this version reads it: its removed switches that were
    off dropped, its moved keys at their new place (``rpl_jax.config.MOVED``)."""
    return config_lib.with_moved_keys(config_lib.without_off_switches(saved))


def config_differences(saved: dict, cfg: Config) -> list[str]:
    """``"key: saved -> now"`` for every config key that differs, except :data:`RESUMABLE_KEYS`;
    shape/structure keys are marked ``(static)``; a removed switch that the saved run left off, or
    a key that moved, is no difference."""
    saved_flat = config_lib.flat(config_lib.from_dict(saved_config(saved), check_env=False))
    static = set(config_lib.static_config(cfg))
    out = []
    for key, now in config_lib.flat(cfg).items():
        if key not in RESUMABLE_KEYS and saved_flat[key] != now:
            out.append(f"{key}: {saved_flat[key]!r} in the checkpoint, {now!r} now{' (static)' if key in static else ''}")
    return out


def _check_not_retired(directory: str, saved: dict) -> None:
    """A ``ValueError`` when the checkpoint's resolved config ``saved`` (its removed switches
    that were off dropped) names a removed key: its run trained in a way this version cannot."""
    on = config_lib.switches_on(saved)
    if on:
        raise ValueError(f"cannot resume from {directory}: its run trained with {', '.join(on)}, which this "
                         "version removed (docs/config_reference.md says why); start a new run")
    retired = [k for k in config_lib.RETIRED if config_lib.holds(saved, k)]
    if retired:
        raise ValueError(f"cannot resume from {directory}: it was written before the residual recipe "
                         f"(its config names {', '.join(retired)}, and its state holds that version's burn-in "
                         "gate); start a new run")


class NoCheckpoint(ValueError):
    """A run directory that holds no committed checkpoint (a run stopped before its first)."""


class Damaged(ValueError):
    """A committed checkpoint that cannot be read, or whose arrays differ from what was written:
    ``reason`` says what failed, the message adds what to do (``hint``)."""

    def __init__(self, directory: str, epoch: int, reason: str, hint: str | None = None):
        self.directory, self.epoch, self.reason = directory, epoch, reason
        hint = hint or f"move {os.path.join(directory, str(epoch))} aside to resume from the checkpoint before it"
        super().__init__(f"checkpoint {epoch} in {directory} cannot be read ({reason}); {hint}")

    def with_hint(self, hint: str) -> "Damaged":
        return Damaged(self.directory, self.epoch, self.reason, hint)


def damaged(directory: str, epoch: int, error: Exception, hint: str | None = None) -> Damaged:
    """The one error for a committed checkpoint that cannot be read (files truncated or edited);
    ``hint`` replaces the default advice (move it aside)."""
    first = (str(error).strip().splitlines() or [""])[0]
    return Damaged(directory, epoch, f"{type(error).__name__}: {first[:300]}", hint)


def _older_hint(directory: str, epoch: int, older: int | None, steps: int = 2) -> str:
    """The advice of :func:`damaged` once the next-older checkpoint was checked (of ``steps``)."""
    if older is None and steps == 1:
        return "it is the only checkpoint: restore its files from a copy, or start a new run"
    if older is None:
        return "no older checkpoint is intact; start a new run"
    return (f"the next-older checkpoint, {older}, is intact: resume from it with --resume-from-older (which moves "
            f"checkpoint {epoch} to {DAMAGED_DIRNAME}/), or move {os.path.join(directory, str(epoch))} aside")


class _Drop(logging.Filter):
    """Drops the log records whose message starts with one of ``prefixes``."""

    def __init__(self, *prefixes: str):
        super().__init__()
        self.prefixes = prefixes

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith(self.prefixes)


# What orbax warns about every read-only manager, which is how this module reads checkpoints.
_READ_ONLY_NOTICE = _Drop("Given directory is read only")


def _read_only(directory: str) -> ocp.CheckpointManager:
    """A read-only manager of ``directory``, without orbax's notices that it is read only."""
    _quiet_closed_loop_callbacks()
    logger = logging.getLogger("absl")  # orbax logs through absl
    logger.addFilter(_READ_ONLY_NOTICE)
    try:
        options = ocp.CheckpointManagerOptions(read_only=True, save_interval_steps=0, create=False,
                                               cleanup_tmp_directories=False)
        return ocp.CheckpointManager(directory, options=options)
    finally:
        logger.removeFilter(_READ_ONLY_NOTICE)


def _closed_loop_callback(unraisable) -> bool:
    """Whether an unraisable error is tensorstore completing a read after orbax's event loop
    closed: when one array of a damaged checkpoint fails, orbax closes the loop while the other
    reads are in flight, and each of them then reports "Event loop is closed"."""
    if not (isinstance(unraisable.exc_value, RuntimeError) and str(unraisable.exc_value) == "Event loop is closed"):
        return False
    tb = unraisable.exc_traceback
    while tb is not None:
        if tb.tb_frame.f_code.co_name == "call_soon_threadsafe":
            return True
        tb = tb.tb_next
    return False


def _quiet_closed_loop_callbacks() -> None:
    """Installs (once) a ``sys.unraisablehook`` that drops :func:`_closed_loop_callback` errors,
    which would print tracebacks around the one clear error of a damaged checkpoint, and passes
    every other one to the hook it replaces."""
    if getattr(sys.unraisablehook, "_rpl_jax_quiet", False):
        return
    previous = sys.unraisablehook

    def hook(unraisable):
        if not _closed_loop_callback(unraisable):
            previous(unraisable)

    hook._rpl_jax_quiet = True
    sys.unraisablehook = hook


def _read_meta(manager: ocp.CheckpointManager, directory: str, epoch: int) -> dict:
    """The metadata of step ``epoch``; :class:`Damaged` where it cannot be read."""
    try:
        meta = manager.restore(epoch, args=ocp.args.Composite(meta=ocp.args.JsonRestore())).meta
    except Exception as e:  # noqa: BLE001 - orbax and json raise many kinds for a damaged file
        raise damaged(directory, epoch, e) from None
    if not isinstance(meta, dict) or "epoch" not in meta:
        raise damaged(directory, epoch, ValueError(f"its metadata is {type(meta).__name__} without an epoch"))
    return meta


def _read_checked(manager: ocp.CheckpointManager, directory: str, epoch: int) -> tuple[dict, dict]:
    """``(state, meta)`` of step ``epoch`` with every array's digest checked; :class:`Damaged`
    where a file cannot be read or an array differs from what was written."""
    meta = _read_meta(manager, directory, epoch)
    try:
        saved = manager.restore(epoch, args=ocp.args.Composite(state=ocp.args.StandardRestore()))
    except Exception as e:  # noqa: BLE001 - a truncated or edited array file: tensorstore, orbax, OS errors
        raise damaged(directory, epoch, e) from None
    state = dict(saved.state)
    changed = changed_arrays(state, meta.get("digests"))
    if changed:
        shown = ", ".join(changed[:4]) + (f" and {len(changed) - 4} more" if len(changed) > 4 else "")
        raise damaged(directory, epoch, ValueError(f"{len(changed)} array(s) differ from what was written: {shown}"))
    return state, meta


def _next_intact(manager: ocp.CheckpointManager, directory: str, below: int) -> int | None:
    """The newest step older than ``below`` whose metadata and arrays read back as written."""
    for epoch in sorted((s for s in manager.all_steps() if s < below), reverse=True):
        try:
            _read_checked(manager, directory, epoch)
        except Damaged:
            continue
        return epoch
    return None


def latest_meta(run_dir: str, older: bool = False) -> dict:
    """The metadata of a run's newest committed checkpoint (read only); :class:`NoCheckpoint`
    where there is none, one :class:`Damaged` naming it (and the next-older intact checkpoint)
    where it cannot be read; with ``older``, the newest readable one's instead."""
    directory = os.path.abspath(os.path.join(run_dir, DIRNAME))
    if not os.path.isdir(directory):
        raise NoCheckpoint(f"{run_dir}: no {DIRNAME}/ directory to resume from")
    manager = _read_only(directory)
    try:
        steps = sorted(manager.all_steps(), reverse=True)
        if not steps:
            raise NoCheckpoint(f"no committed checkpoint in {directory}")
        first = None
        for epoch in steps:
            try:
                return _read_meta(manager, directory, epoch)
            except Damaged as e:
                if not older:
                    raise e.with_hint(_older_hint(directory, epoch, _next_intact(manager, directory, epoch),
                                                  len(steps))) from None
                first = first or e
        raise first.with_hint("no older checkpoint can be read either; start a new run")
    finally:
        manager.close()


def read_state(run_dir: str, epoch: int | None = None) -> tuple[dict, dict]:
    """``(state, meta)`` of a committed checkpoint (the newest by default) as saved: a nested
    mapping of numpy arrays (see :func:`to_host`) and the metadata (for inspection and tests)."""
    directory = os.path.abspath(os.path.join(run_dir, DIRNAME))
    manager = _read_only(directory)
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
        self.fell_back: list[tuple[int, str, str]] = []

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
        return _read_meta(self.manager, self.directory, epoch)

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
        # the old behaviour) is no difference; the hash stored then did not cover it. So is a
        # removed switch that the run left off.
        saved = saved_config(meta["config"])
        _check_not_retired(self.directory, saved)
        saved_cfg = config_lib.from_dict(saved, check_env=False)
        if config_lib.static_hash(saved_cfg) != config_lib.static_hash(self.cfg):
            problems.append("static config hash differs (shapes or compiled structure changed)")
        problems += config_differences(saved, self.cfg)
        if problems:
            raise ValueError(f"cannot resume from {self.directory}: the run differs from the checkpoint:\n  "
                             + "\n  ".join(problems))

    def restore(self, template: Any, hp: Any = None, older: bool = False) -> tuple[Any, int]:
        """``(state, epoch)`` of the newest committed checkpoint, checked against this run
        (:meth:`check`) and shaped like ``template`` (e.g. ``jax.eval_shape`` of the init).

        A damaged newest checkpoint is one :class:`Damaged` naming it and the next-older intact
        one; with ``older`` the restore takes that one instead, moves the damaged step(s) to
        ``RUN_DIR/damaged_checkpoints/`` (listed in :attr:`fell_back`, ``[(epoch, reason, moved
        to)]``) and resumes from it.

        ``hp``: this run's traced coefficients (the state's ``hp``, with its seed axis). A
        coefficient the checkpoint lacks (added to rpl_jax after it was written) is taken from
        ``hp``, with a warning: :meth:`check` has found the saved config, read with today's
        defaults, equal to this run's, and a new option's default is the old behaviour."""
        _quiet_closed_loop_callbacks()
        steps = sorted(self.manager.all_steps(), reverse=True)
        if not steps:
            raise ValueError(f"no committed checkpoint in {self.directory}")
        skipped: list[Damaged] = []
        for epoch in steps:
            try:
                meta = _read_meta(self.manager, self.directory, epoch)
                self.check(meta)  # a config difference is no damage: it ends the restore
                state, meta = _read_checked(self.manager, self.directory, epoch)
            except Damaged as e:
                if not older:
                    raise e.with_hint(_older_hint(self.directory, epoch,
                                                  _next_intact(self.manager, self.directory, epoch), len(steps))) from None
                skipped.append(e)
                continue
            break
        else:
            raise skipped[0].with_hint("no older checkpoint is intact either; start a new run")
        self.fell_back = [(e.epoch, e.reason, self._move_aside(e.epoch)) for e in skipped]
        if skipped:
            self.manager.reload()  # the moved steps are gone: the next save is after `epoch`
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

    def _move_aside(self, epoch: int) -> str:
        """Moves step ``epoch`` to ``RUN_DIR/damaged_checkpoints/<epoch>[-k]``; returns the path."""
        root = os.path.join(os.path.dirname(self.directory), DAMAGED_DIRNAME)
        os.makedirs(root, exist_ok=True)
        target, k = os.path.join(root, str(epoch)), 0
        while os.path.lexists(target):
            k += 1
            target = os.path.join(root, f"{epoch}-{k}")
        if jax.process_index() == 0:  # one process moves the shared directory
            shutil.move(os.path.join(self.directory, str(epoch)), target)
        return target

    def close(self) -> None:
        """Waits for pending saves, then releases the manager."""
        self.manager.wait_until_finished()
        self.manager.close()
