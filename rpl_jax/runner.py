"""The host side of training: the epoch loop, run-directory logs, progress, checkpoints.

A run directory holds ``config.yaml`` (resolved), ``metrics.csv`` (one row per epoch per
seed), ``tb/seed_<s>/`` (TensorBoard events, when ``tensorboardX`` is installed),
``checkpoints/`` (:mod:`rpl_jax.checkpoint`), ``policy/seed_<s>/`` (:mod:`rpl_jax.export`),
``library.log`` (orbax's log, :func:`library_log`), ``damaged_checkpoints/`` (after a resume
fell back past a damaged checkpoint) and plots (``rpl-jax plot``); while a process trains in
it, ``.train.lock`` (:func:`claim_run_dir`).
"""

from __future__ import annotations

import contextlib
import csv
import io
import logging
import math
import os
import shutil
import signal
import sys
import time
from typing import Any, Callable, Sequence

import numpy as np

from rpl_jax import config as config_lib
from rpl_jax.config import files as config_files
from rpl_jax.config import Config

METRICS_FILE = "metrics.csv"
CONFIG_FILE = "config.yaml"
# Exit status after SIGTERM / SIGINT (a final checkpoint was written): 128 + SIGTERM.
INTERRUPTED = 128 + signal.SIGTERM

# The per-epoch line's fields: (metric, label, format), means over the runs, in this order; the
# counts are shown only where not 0, actor_on as the runs whose actor trained (all metrics are
# in metrics.csv).
SHOWN = (("eval_success", "eval", "{:.3f}"), ("eval_return", "ret", "{:.3g}"), ("critic_loss", "critic", "{:.3g}"),
         ("actor_loss", "actor", "{:.3g}"), ("q_mean", "Q", "{:.3g}"), ("critic_gap", "gap", "{:.2f}"))
COUNTED = (("nan_resets", "nan resets"), ("skipped_updates", "skipped updates"))


class EventFile:
    """One TensorBoard event file under ``logdir``, written synchronously: each
    :meth:`add_scalars` is one event record, on disk (flushed to the OS) when it returns, so a
    kill loses no event of an epoch that a checkpoint covers. (tensorboardX's SummaryWriter
    hands events to a background thread, and its ``flush`` does not wait for the events still
    queued: a kill after a checkpoint could lose the last epochs' events for good, since the
    resumed run starts after them.) ``purge_step`` starts the file with TensorBoard's
    restart marker: events at that step or later in earlier files are dropped on reading."""

    def __init__(self, logdir: str, purge_step: int | None = None):
        from tensorboardX.event_file_writer import EventsWriter
        from tensorboardX.proto.event_pb2 import Event, SessionLog
        from tensorboardX.proto.summary_pb2 import Summary

        self._event, self._summary = Event, Summary
        os.makedirs(logdir, exist_ok=True)
        # tensorboardX names a file by the second and the host: a suffix in nanoseconds keeps a
        # resume started within the same second from overwriting it, and the names in time order.
        self._writer = EventsWriter(os.path.join(logdir, "events"), filename_suffix=f".{time.time_ns()}")
        if purge_step is not None:
            self._writer.write_event(Event(step=purge_step, wall_time=time.time(),
                                           session_log=SessionLog(status=SessionLog.START)))
        self._writer.flush()

    def add_scalars(self, values: dict[str, float], step: int) -> None:
        """One event at ``step`` holding every scalar of ``values``, flushed."""
        summary = self._summary(value=[self._summary.Value(tag=k, simple_value=float(v)) for k, v in values.items()])
        self._writer.write_event(self._event(step=int(step), wall_time=time.time(), summary=summary))
        self._writer.flush()

    def flush(self) -> None:
        self._writer.flush()

    def close(self) -> None:
        self._writer.close()


def _summary_writer():
    """:class:`EventFile`, or None (saying so once) without tensorboardX."""
    try:
        import tensorboardX  # noqa: F401
    except ImportError:
        print("TensorBoard events are not written: tensorboardX is not installed (pip install "
              "\"rpl_jax[tensorboard]\"); metrics.csv has every metric", file=sys.stderr)
        return None
    return EventFile


def row_epoch(row: dict) -> float | None:
    """The epoch of a ``csv.DictReader`` row of ``metrics.csv``, or None for a row that a kill
    cut short (missing fields, or an epoch that does not parse)."""
    if None in row or None in row.values():
        return None
    try:
        return float(row["epoch"])
    except (KeyError, ValueError):
        return None


def kept_rows(path: str, resume_epoch: int) -> list[dict]:
    """The rows of ``metrics.csv`` at ``path`` from epochs before ``resume_epoch``, leaving out
    a row that a kill cut short (:func:`row_epoch`)."""
    with open(path, newline="") as f:
        return [r for r in csv.DictReader(f) if (e := row_epoch(r)) is not None and e < resume_epoch]


# Columns every metrics.csv has: RunLog writes "seed", "wall_s", then the metrics sorted.
LEADING_COLUMNS = ("seed", "wall_s")
REQUIRED_COLUMNS = ("epoch", "env_steps")


def _epochs_text(epochs: list[int]) -> str:
    """``[0, 1, 2, 5]`` as ``"0-2, 5"``."""
    spans: list[list[int]] = []
    for e in epochs:
        if spans and e == spans[-1][1] + 1:
            spans[-1][1] = e
        else:
            spans.append([e, e])
    return ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in spans)


def _redo(resume_epoch: int) -> str:
    """What to do about a damaged ``metrics.csv``: the end of each of :func:`resumed_rows`'s errors."""
    return (f"restore it from a copy, or move it aside to start a new one at epoch {resume_epoch} (the rows of the "
            "earlier epochs are then not in it)")


def _read_table(path: str, redo: str) -> list[list[str]]:
    """The CSV table of ``path``: a ``ValueError`` for a file that cannot be read, is not
    UTF-8, holds NUL bytes or is not CSV."""
    text = config_files.read_text(path, f": it is damaged; {redo}")
    if "\0" in text:
        line = text[:text.index("\0")].count("\n") + 1
        raise ValueError(f"{path}: contains NUL bytes (at line {line}): it is damaged; {redo}")
    try:
        return list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as e:
        raise ValueError(f"{path}: not a CSV table ({e}): it is damaged; {redo}") from None


def _check_header(path: str, header: list[str], redo: str) -> None:
    """A ``ValueError`` unless ``header`` is one that :class:`RunLog` writes."""
    metrics = header[len(LEADING_COLUMNS):]
    problems = []
    if tuple(header[:len(LEADING_COLUMNS)]) != LEADING_COLUMNS:
        problems.append(f"it starts with {', '.join(header[:2]) or '(nothing)'}, not {', '.join(LEADING_COLUMNS)}")
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        problems.append(f"no {' or '.join(missing)} column")
    if metrics != sorted(metrics) or len(set(header)) != len(header) or not all(header):
        problems.append("its metric columns are not the sorted, distinct names that a run writes")
    if problems:
        shown = ",".join(header)
        shown = shown if len(shown) <= 200 else shown[:200] + "..."
        raise ValueError(f"{path}: the header is not one that a run writes ({'; '.join(problems)}): {shown}; {redo}")


def _check_complete(path: str, kept: list[dict], resume_epoch: int, seeds: Sequence[int], redo: str) -> None:
    """A ``ValueError`` unless ``kept`` has one row per seed for every epoch before ``resume_epoch``."""
    have = set()
    for r in kept:
        try:
            have.add((int(r["seed"]), int(float(r["epoch"]))))
        except ValueError:
            raise ValueError(f"{path}: a row's seed or epoch is not a number (seed {r['seed']!r:.40}, epoch "
                             f"{r['epoch']!r:.40}): it is damaged; {redo}") from None
    lost = {s: [e for e in range(resume_epoch) if (int(s), e) not in have] for s in seeds}
    lost = {s: es for s, es in lost.items() if es}
    if lost:
        count = sum(len(es) for es in lost.values())
        where = "; ".join(f"seed {s}: epoch(s) {_epochs_text(es)}" for s, es in lost.items())
        raise ValueError(f"{path}: {count} of its {resume_epoch * len(seeds)} row(s) before the checkpoint's epoch "
                         f"{resume_epoch} are missing ({where}); the file was cut or emptied: {redo}")


def resumed_rows(path: str, resume_epoch: int, seeds: Sequence[int]) -> list[dict]:
    """:func:`kept_rows` of a resumed run's ``metrics.csv``, after checking that the file is
    the one its run wrote: UTF-8 CSV text, the header RunLog writes (``seed``, ``wall_s``,
    then the metric names sorted, ``epoch`` and ``env_steps`` among them), whole rows (only
    the last one may be cut short by a kill) and one row per seed for every epoch before
    ``resume_epoch``. Anything else is one ``ValueError`` naming the file and what is wrong,
    so that a damaged or cut file is not silently rewritten with fewer rows."""
    redo = _redo(resume_epoch)
    table = _read_table(path, redo)
    if not table:
        raise ValueError(f"{path}: empty, but the checkpoint is after epoch {resume_epoch}: "
                         f"{resume_epoch * len(seeds)} row(s) ({resume_epoch} epoch(s) x {len(seeds)} seed(s)) are "
                         f"missing; {redo}")
    header = table[0]
    _check_header(path, header, redo)
    for i, row in enumerate(table[1:-1], start=2):  # the last row may be one that a kill cut short
        if len(row) != len(header):
            raise ValueError(f"{path}: line {i} has {len(row)} field(s), the header {len(header)}: it is damaged; "
                             f"{redo}")
    kept = kept_rows(path, resume_epoch)
    _check_complete(path, kept, resume_epoch, seeds, redo)
    return kept


class RunLog:
    """``metrics.csv`` and TensorBoard events of one run directory whose seeds are ``seeds``.

    With ``resume_epoch`` the CSV keeps only the rows of earlier epochs (later ones were
    written after the checkpoint and are run again) and TensorBoard discards the later
    events (``purge_step``). A damaged or cut CSV is refused first (:func:`resumed_rows`); a
    missing one (moved aside) starts anew at ``resume_epoch``, saying so.
    """

    def __init__(self, run_dir: str, seeds: Sequence[int], resume_epoch: int = 0, steps_per_epoch: int = 0):
        self.run_dir, self.seeds = run_dir, list(seeds)
        os.makedirs(run_dir, exist_ok=True)
        path = os.path.join(run_dir, METRICS_FILE)
        self._writer = None
        if resume_epoch and os.path.exists(path):
            kept = resumed_rows(path, resume_epoch, self.seeds)
            # The kept rows replace the file in one rename: a kill meanwhile loses none of them.
            tmp = path + ".tmp"
            with open(tmp, "w", newline="") as f:
                if kept:
                    w = csv.DictWriter(f, fieldnames=list(kept[0]))
                    w.writeheader()
                    w.writerows(kept)
            os.replace(tmp, path)
            self._file = open(path, "a", newline="")
            if kept:
                self._writer = csv.DictWriter(self._file, fieldnames=list(kept[0]))
        else:
            if resume_epoch:
                print(f"{path} is missing: a new one starts at epoch {resume_epoch} (the earlier epochs' rows are "
                      "not in it)", file=sys.stderr)
            self._file = open(path, "w", newline="")
        writer_cls = _summary_writer()
        self._tb = []
        if writer_cls is not None:
            # The last kept epoch logged at step resume_epoch * steps_per_epoch; later ones go.
            purge = resume_epoch * steps_per_epoch + 1 if resume_epoch else None
            self._tb = [writer_cls(os.path.join(run_dir, "tb", f"seed_{s}"), purge_step=purge) for s in self.seeds]

    def _start(self, fields: list[str]) -> None:
        self._writer = csv.DictWriter(self._file, fieldnames=fields)
        self._writer.writeheader()

    def write(self, metrics: dict[str, np.ndarray], wall_s: float) -> None:
        """One epoch: ``metrics`` leaves ``[len(seeds)]``."""
        if self._writer is None:
            self._start(["seed", "wall_s", *sorted(metrics)])
        elif list(self._writer.fieldnames) != ["seed", "wall_s", *sorted(metrics)]:  # a resumed file's header
            now = {"seed", "wall_s", *metrics}
            extra = sorted(set(self._writer.fieldnames) - now)
            lacks = sorted(now - set(self._writer.fieldnames))
            raise ValueError(f"{self._file.name}: its columns are not this run's metrics (not in the file: "
                             f"{', '.join(lacks) or '-'}; only in the file: {', '.join(extra) or '-'}): was its "
                             "header edited? Restore it, or move it aside to start a new one")
        for i, seed in enumerate(self.seeds):
            self._writer.writerow({"seed": seed, "wall_s": f"{wall_s:.3f}", **{k: float(v[i]) for k, v in metrics.items()}})
        self._file.flush()
        for i, tb in enumerate(self._tb):  # on disk before the epoch's checkpoint starts
            tb.add_scalars({k: float(v[i]) for k, v in metrics.items()}, int(metrics["env_steps"][i]))

    def close(self) -> None:
        self._file.close()
        for tb in self._tb:
            tb.close()


class Progress:
    """A one-line progress bar redrawn with a carriage return (only on a terminal)."""

    def __init__(self, total_epochs: int, stream=None, width: int = 24):
        self.total, self.width = total_epochs, width
        self.stream = sys.stderr if stream is None else stream
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self._first: tuple[int, float] | None = None  # (epochs done, time) at the first update

    def eta(self, epochs_done: int, now: float | None = None) -> float:
        """Seconds left, from the epochs after the first one seen (whose time holds the compile):
        NaN until a second update."""
        now = time.perf_counter() if now is None else now
        if self._first is None:
            self._first = (epochs_done, now)
            return math.nan
        done0, t0 = self._first
        if epochs_done <= done0:
            return math.nan
        return (now - t0) / (epochs_done - done0) * max(self.total - epochs_done, 0)

    def update(self, epochs_done: int, env_steps: float, steps_per_s: float, success: float) -> None:
        eta = self.eta(epochs_done)
        if not self.enabled:
            return
        frac = epochs_done / max(self.total, 1)
        bar = "#" * int(frac * self.width)
        eta_text = f"{eta:,.0f}s" if math.isfinite(eta) else "?"
        self.stream.write(f"\r[{bar:<{self.width}}] epoch {epochs_done}/{self.total}  env steps {env_steps:,.0f}  "
                          f"{steps_per_s:,.0f} steps/s  success {success:.3f}  eta {eta_text}\033[K")
        self.stream.flush()

    def clear(self) -> None:
        if self.enabled:
            self.stream.write("\r\033[K")
            self.stream.flush()


@contextlib.contextmanager
def stop_requests():
    """Yields a list that becomes non-empty when SIGTERM or SIGINT arrives (handlers restored
    on exit): the loop finishes its epoch, checkpoints and stops."""
    requests: list[int] = []
    previous = {}

    def handler(signum, frame):
        requests.append(signum)

    for sig in (signal.SIGTERM, signal.SIGINT):
        previous[sig] = signal.signal(sig, handler)
    try:
        yield requests
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h)


LOCK_FILE = ".train.lock"


def holds_results(run_dir: str) -> bool:
    """Whether a run directory holds anything a run produced: an exported policy, a committed
    checkpoint step or a logged epoch (more than the header of ``metrics.csv``)."""
    if os.path.isdir(os.path.join(run_dir, "policy")):
        return True
    ckpt = os.path.join(run_dir, "checkpoints")
    if os.path.isdir(ckpt) and any(n.isdigit() for n in os.listdir(ckpt)):
        return True
    try:
        with open(os.path.join(run_dir, "metrics.csv")) as f:
            return sum(1 for _ in f) > 1
    except OSError:
        return False


def _holder_pid(run_dir: str) -> str:
    try:
        with open(os.path.join(run_dir, LOCK_FILE)) as f:
            return f.read(32).strip() or "unknown"
    except OSError:
        return "unknown"


def lock_holder(run_dir: str) -> str | None:
    """The pid (as written in ``.train.lock``) of a live process holding ``run_dir``, or None
    when none does. Takes the directory's lock for a moment when it is free."""
    import fcntl

    try:
        fd = os.open(run_dir, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return _holder_pid(run_dir)
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def busy_error(run_dir: str, holder: str) -> ValueError:
    return ValueError(f"{run_dir}: another process (pid {holder}) is training in this directory; wait for it to "
                      "stop, or choose another directory")


@contextlib.contextmanager
def claim_run_dir(run_dir: str):
    """Holds an exclusive lock on ``run_dir`` (a ``flock`` of the directory itself; its
    ``.train.lock`` file names the holder's pid) while training writes it: a second ``train
    --resume DIR`` (or ``--out DIR``, or sweep) of the same directory gets one ``ValueError``
    naming the holder's pid before it compiles anything, instead of two processes overwriting
    each other's checkpoints and logs. Deleting the file does not free the lock; the kernel drops
    it when its holder dies. The file is removed on exit, and the directory too when this call
    made it and nothing else was written there (a config error found while building the trainer
    leaves no empty run directory behind). When this call made the directory and the run fails
    before it produced anything (:func:`holds_results`; e.g. out of memory in its first epoch),
    what it wrote there goes too, so the same ``--out`` works again."""
    import fcntl

    made = not os.path.isdir(run_dir)
    os.makedirs(run_dir, exist_ok=True)
    path = os.path.join(run_dir, LOCK_FILE)
    dfd = os.open(run_dir, os.O_RDONLY)  # the lock is on the directory: deleting the file does not free it
    try:
        fcntl.flock(dfd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(dfd)
        raise busy_error(run_dir, _holder_pid(run_dir)) from None
    try:
        with open(path, "w") as f:  # who holds it, for the error above
            f.write(f"{os.getpid()}\n")
        yield path
    except BaseException:
        if made and not holds_results(run_dir):  # e.g. out of memory in the first epoch: nothing to keep
            for name in os.listdir(run_dir):
                entry = os.path.join(run_dir, name)
                if os.path.isdir(entry):
                    shutil.rmtree(entry, ignore_errors=True)
                elif name != LOCK_FILE:
                    with contextlib.suppress(OSError):
                        os.remove(entry)
        raise
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)  # while still holding the lock
        os.close(dfd)
        if made:
            with contextlib.suppress(OSError):  # not empty (the run wrote its files), or gone
                os.rmdir(run_dir)


LIBRARY_LOG = "library.log"
# Loggers of the libraries a run uses whose INFO records go to RUN_DIR/library.log (orbax logs
# through absl's logger; jax's own warnings keep their handlers).
LIBRARY_LOGGERS = ("absl",)


@contextlib.contextmanager
def library_log(run_dir: str):
    """While training in ``run_dir``: the records of :data:`LIBRARY_LOGGERS` (orbax's save
    and restore notes) go to ``RUN_DIR/library.log`` (from INFO on, created at the first one),
    and only their warnings and errors to stderr as well, as before. The loggers' levels,
    handlers and propagation are restored on exit."""
    fmt = logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s")
    to_file = logging.FileHandler(os.path.join(run_dir, LIBRARY_LOG), delay=True)
    to_file.setFormatter(fmt)
    to_stderr = logging.StreamHandler(sys.stderr)
    to_stderr.setLevel(logging.WARNING)
    to_stderr.setFormatter(logging.Formatter("%(levelname)s:%(name)s:%(message)s"))
    saved = []
    for name in LIBRARY_LOGGERS:
        logger = logging.getLogger(name)
        saved.append((logger, logger.level, logger.propagate))
        logger.setLevel(logging.INFO)
        logger.propagate = False
        logger.addHandler(to_file)
        logger.addHandler(to_stderr)
    try:
        yield
    finally:
        for logger, level, propagate in saved:
            logger.removeHandler(to_file)
            logger.removeHandler(to_stderr)
            logger.setLevel(level)
            logger.propagate = propagate
        to_file.close()


def write_config(run_dir: str, cfg: Config) -> None:
    os.makedirs(run_dir, exist_ok=True)
    with open(os.path.join(run_dir, CONFIG_FILE), "w") as f:
        f.write(config_lib.dump(cfg))


def _timed_epoch(epoch_fn: Callable, ts: Any) -> tuple[Any, dict, float]:
    """One call of ``epoch_fn``: the new state, its metrics fetched to the host and the
    seconds both took."""
    from rpl_jax.sharding import fetch

    t0 = time.perf_counter()
    ts, metrics = epoch_fn(ts)
    metrics = fetch(metrics)
    return ts, metrics, time.perf_counter() - t0


def _show_epoch(progress: Progress, line: Callable[[int, dict, float], None] | None, done: int, metrics: dict,
                rate: float, steps_per_epoch: int, shown: float) -> float:
    """The epoch's line (when ``line``) and the progress bar after ``done`` epochs; returns the
    bar's success figure: this epoch's mean ``eval_success``, or ``shown`` where it has none."""
    if line is not None:
        progress.clear()
        line(done - 1, metrics, rate)
    success = float(np.mean(metrics["eval_success"]))
    if not np.isnan(success):  # an epoch that train.eval.every skipped keeps the last figure
        shown = success
    progress.update(done, done * steps_per_epoch, rate, shown)
    return shown


def run_epochs(
    epoch_fn: Callable,
    ts: Any,
    *,
    start: int,
    epochs: int,
    logs: Sequence[tuple[RunLog, slice]],
    steps_per_epoch: int,
    progress: Progress,
    checkpoint: Callable[[int, Any], None] | None = None,
    every: int = 0,
    line: Callable[[int, dict, float], None] | None = None,
    after_epoch: Callable[[int, Any, dict], None] | None = None,
) -> tuple[Any, int, bool]:
    """Runs epochs ``start .. epochs - 1`` of the vmapped ``epoch_fn``.

    Each log receives its slice of the run axis; ``checkpoint(epochs_done, ts)`` runs every
    ``every`` epochs and after the last one (and after the current epoch on SIGTERM/SIGINT);
    ``line(epoch, metrics, steps_per_s)`` prints a per-epoch line; ``after_epoch(epochs_done,
    ts, metrics)`` sees each epoch's state and host metrics (e.g. :mod:`rpl_jax.best_policy`).

    Returns ``(ts, epochs_done, interrupted)``.
    """
    done, saved = start, start
    runs = sum(s.stop - s.start for _, s in logs)
    shown = math.nan  # the progress bar's success figure
    with stop_requests() as stop:
        while done < epochs and not stop:
            ts, metrics, elapsed = _timed_epoch(epoch_fn, ts)
            done += 1
            for log, part in logs:
                log.write({k: np.asarray(v)[part] for k, v in metrics.items()}, elapsed)
            rate = runs * steps_per_epoch / elapsed
            shown = _show_epoch(progress, line, done, metrics, rate, steps_per_epoch, shown)
            if after_epoch is not None:
                after_epoch(done, ts, metrics)
            if checkpoint is not None and every and done % every == 0:
                checkpoint(done, ts)
                saved = done
        progress.clear()
        interrupted = bool(stop)
        if checkpoint is not None and every and saved != done:
            checkpoint(done, ts)
    return ts, done, interrupted


def epoch_line(steps_per_epoch: int, updates_per_epoch: int = 0) -> Callable[[int, dict, float], None]:
    """The per-epoch printer: mean over runs of :data:`SHOWN`; with ``updates_per_epoch``, a
    warning on stderr when some run skipped every update of the epoch (non-finite losses)."""

    def line(epoch: int, metrics: dict, rate: float) -> None:
        fields = [f"{label} {fmt.format(float(np.mean(metrics[k])))}" for k, label, fmt in SHOWN if k in metrics]
        if "actor_on" in metrics:
            on = np.atleast_1d(np.asarray(metrics["actor_on"]))
            fields.append(f"actor on {int(np.sum(on > 0))}/{on.size}")
        fields += [f"{label} {float(np.sum(metrics[k])):.0f}" for k, label in COUNTED
                   if k in metrics and float(np.sum(metrics[k])) != 0]
        print(f"epoch {epoch:4d}  steps {(epoch + 1) * steps_per_epoch:,}  {'  '.join(fields)}  "
              f"{rate:,.0f} env steps/s", flush=True)
        skipped = np.atleast_1d(np.asarray(metrics.get("skipped_updates", 0.0)))
        stuck = np.flatnonzero(skipped >= updates_per_epoch) if updates_per_epoch else []
        if len(stuck):
            print(f"warning: epoch {epoch}: run(s) {stuck.tolist()} skipped all {updates_per_epoch} updates (a loss or "
                  "metric was not finite), so their learner did not move; look for NaN in the controller's actions "
                  "or the observations, e.g. at HER's relabelled goals", file=sys.stderr, flush=True)

    return line
