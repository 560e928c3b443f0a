"""Training and evaluation plots (matplotlib, Agg canvas; PNG and SVG).

- :func:`plot_curves`: any metric over training (return, critic loss, average Q: the Twist-RL
  report's figures 2-4), median over seeds with a +-1 standard-error band, one curve per run;
- :func:`plot_success`: success rate against env steps (residual vs scratch, the Residual
  Policy Learning report's figures 2-4), with each baseline controller's success as a
  constant dashed line;
- :func:`plot_panels`: the same runs along several x axes side by side (env steps and
  wall-clock);
- :func:`plot_tracking_errors`: the pusher's translation and rotation error over an
  episode, one line per approach (Chen, Dai and Kövecses' pusher paper, figure 2b/2c).

A curve is ``(x [E], y [E] or [S seeds, E])``. :func:`curves_from_csvs` builds curves from the
``metrics.csv`` files that ``rpl-jax train`` writes (one row per seed and epoch).
Figures are drawn on ``matplotlib.figure.Figure`` directly: no pyplot, no global backend.
"""

from __future__ import annotations

import csv
import io
import os
import pathlib
from typing import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import EngFormatter

Curve = tuple  # (x [E], y [E] or [S, E])


def read_metrics(path: str | pathlib.Path) -> dict[str, np.ndarray]:
    """Columns of a ``metrics.csv`` as float arrays (one entry per row).

    A last row that a kill cut short is left out, as a resumed run leaves it out
    (:func:`rpl_jax.runner.row_epoch`); any other row with missing or extra fields, or a value
    that is not a number, is a ``ValueError`` naming the file, the line and the column."""
    from rpl_jax.runner import row_epoch  # runner imports no jax

    try:
        with open(path, newline="", encoding="utf-8") as f:
            text = f.read()
        reader = csv.DictReader(io.StringIO(text, newline=""))
        rows, fields = list(reader), reader.fieldnames or []
    except OSError as e:
        raise ValueError(f"cannot read {path}: {e.strerror}") from None
    except UnicodeDecodeError as e:
        raise ValueError(f"{path}: not a metrics CSV (not UTF-8 text: byte offset {e.start})") from None
    except csv.Error as e:
        raise ValueError(f"{path}: not a metrics CSV ({e})") from None
    if rows and "epoch" in fields:
        # A kill can also cut the last row inside a value: no final newline, a value that is no number.
        unended = not text.endswith(("\n", "\r"))
        if row_epoch(rows[-1]) is None or unended and _row_errors(len(rows) + 1, rows[-1], fields):
            rows = rows[:-1]
    if not rows:
        raise ValueError(f"{path}: no metric rows")
    errors = [e for line, row in enumerate(rows, start=2) for e in _row_errors(line, row, fields)]  # line 1: header
    if errors:
        more = f"\n  ... and {len(errors) - 10} more" if len(errors) > 10 else ""
        raise ValueError(f"{path}: {len(errors)} bad row(s) (only a cut-short last row is skipped):\n  "
                         + "\n  ".join(errors[:10]) + more)
    return {k: np.array([float(r[k]) for r in rows]) for k in fields}


def _row_errors(line: int, row: dict, fields: list) -> list[str]:
    """What is wrong with ``row`` (line ``line`` of the file): not exactly ``fields``, or a value
    that is not a number; empty if nothing."""
    if None in row:
        return [f"line {line}: {len(fields) + len(row[None])} fields, the header has {len(fields)}"]
    missing = [k for k in fields if row[k] is None]
    if missing:
        return [f"line {line}: {len(fields) - len(missing)} fields, the header has {len(fields)} "
                f"(no {', '.join(map(repr, missing))})"]
    errors = []
    for k in fields:
        try:
            float(row[k])
        except ValueError:
            errors.append(f"line {line}, column {k!r}: {row[k]!r} is not a number")
    return errors


def seed_curve(metrics: Mapping[str, np.ndarray], y: str, x: str = "env_steps") -> Curve:
    """``(x [E], y [S, E])`` from ``read_metrics`` columns, grouping rows by ``seed``. Rows go in
    epoch order (``x``'s where there is no ``epoch`` column); ``wall_s``, each epoch's own
    duration, is summed into the wall-clock at each epoch's end."""
    for name in (x, y, "seed"):
        if name not in metrics:
            raise ValueError(f"no column {name!r}; columns: {', '.join(sorted(metrics))}")
    seeds = np.unique(metrics["seed"])
    by = "epoch" if "epoch" in metrics else x
    xs, ys = [], []
    for s in seeds:
        rows = metrics["seed"] == s
        order = np.argsort(metrics[by][rows], kind="stable")
        xv = metrics[x][rows][order]
        xs.append(np.cumsum(xv) if x == "wall_s" else xv)
        ys.append(metrics[y][rows][order])
    epochs = min(len(v) for v in xs)  # a killed run may have written fewer rows for later seeds
    xs, ys = np.stack([v[:epochs] for v in xs]), np.stack([v[:epochs] for v in ys])
    if not np.allclose(xs, xs[0]):
        raise ValueError(f"seeds disagree on {x!r}: cannot take a median across them")
    kept = ~np.all(np.isnan(ys), axis=0)  # epochs without the metric (e.g. train.eval.every)
    return xs[0][kept], ys[:, kept]


def curves_from_csvs(paths: Mapping[str, str | pathlib.Path], y: str, x: str = "env_steps") -> dict[str, Curve]:
    """``{label: metrics.csv}`` -> ``{label: (x, y [S, E])}`` for :func:`plot_curves`."""
    return {label: seed_curve(read_metrics(p), y, x) for label, p in paths.items()}


def median_stderr(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Median over seeds (axis 0) and the standard error of the mean (0 for one seed)."""
    y = np.atleast_2d(np.asarray(y, np.float64))
    n = y.shape[0]
    err = np.std(y, axis=0, ddof=1) / np.sqrt(n) if n > 1 else np.zeros(y.shape[1])
    return np.median(y, axis=0), err


def save(fig: Figure, out: str | pathlib.Path, formats: Sequence[str] = ("png", "svg")) -> list[pathlib.Path]:
    """Writes ``out`` (its suffix, if any, is replaced) once per format; returns the paths."""
    out = pathlib.Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    paths = [out.with_suffix("." + fmt) for fmt in formats]
    for p in paths:
        fig.savefig(p, dpi=120, bbox_inches="tight")
    return paths


def _draw_curves(ax, curves: Mapping[str, Curve]) -> None:
    for label, (x, y) in curves.items():
        med, err = median_stderr(y)
        x = np.asarray(x)
        if len(x) != len(med):
            raise ValueError(f"curve {label!r}: x has {len(x)} points, y has {len(med)}")
        (line,) = ax.plot(x, med, label=label)
        if np.any(err > 0):
            ax.fill_between(x, med - err, med + err, color=line.get_color(), alpha=0.25, linewidth=0)


def run_labels(run_dirs: Sequence[str]) -> list[str]:
    """One legend label per run directory: the shortest trailing path that tells them apart
    (``a/run`` and ``b/run`` become ``a/run`` and ``b/run``, not ``run`` twice)."""
    parts = [pathlib.PurePath(os.path.normpath(os.path.abspath(d))).parts for d in run_dirs]
    for depth in range(1, max(len(p) for p in parts) + 1):
        labels = ["/".join(p[-depth:]) for p in parts]
        if len(set(labels)) == len(labels):
            return labels
    return [str(d) for d in run_dirs]  # the same directory twice: keep what was given


X_LABELS = {"env_steps": "env steps", "wall_s": "wall-clock (s)"}  # wall_s: summed over the epochs
"""The ``metrics.csv`` columns a curve may run along, with their axis labels."""
SUCCESS_YLIM = (-0.02, 1.02)


def plot_panels(panels: Mapping[str, Mapping[str, Curve]], out: str | pathlib.Path, *, ylabel: str,
                title: str | None = None, constants: Mapping[str, float] | None = None,
                ylim: tuple | None = None, logy: bool = False,
                formats: Sequence[str] = ("png", "svg")) -> list[pathlib.Path]:
    """One panel per x axis, side by side on a shared y axis: ``{xlabel: curves}`` (e.g. the
    same runs against env steps and against wall-clock); each panel as :func:`plot_curves`."""
    if not panels:
        raise ValueError("no panels to plot")
    fig = Figure(figsize=(6 * len(panels), 4))
    axes = np.atleast_1d(fig.subplots(1, len(panels), sharey=True))
    for ax, (xlabel, curves) in zip(axes, panels.items()):
        _draw_curves(ax, curves)
        for label, value in (constants or {}).items():
            ax.axhline(value, linestyle="--", linewidth=1.2, color="0.3" if len(constants) == 1 else None,
                       label=label)
        ax.set_xlabel(xlabel)
        ax.xaxis.set_major_formatter(EngFormatter(sep=""))  # 400k, 1.2M: long step counts stay legible
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[0].set_ylabel(ylabel)
    if logy:
        axes[0].set_yscale("log")
    if ylim is not None:
        axes[0].set_ylim(*ylim)
    if title:
        fig.suptitle(title)
    return save(fig, out, formats)


def plot_curves(curves: Mapping[str, Curve], out: str | pathlib.Path, *, ylabel: str,
                xlabel: str = "env steps", title: str | None = None,
                constants: Mapping[str, float] | None = None, ylim: tuple | None = None,
                logy: bool = False, formats: Sequence[str] = ("png", "svg")) -> list[pathlib.Path]:
    """Median +- standard error over seeds of each curve; ``constants`` are dashed lines."""
    return plot_panels({xlabel: curves}, out, ylabel=ylabel, title=title, constants=constants, ylim=ylim,
                       logy=logy, formats=formats)


def plot_success(curves: Mapping[str, Curve], out: str | pathlib.Path, *,
                 controllers: Mapping[str, float] | None = None, title: str | None = None,
                 xlabel: str = "env steps", formats: Sequence[str] = ("png", "svg")) -> list[pathlib.Path]:
    """Success rate vs env steps (e.g. ``{"RPL": ..., "scratch": ...}``), with each baseline
    controller's success rate (``{"controller": 0.8}``) as a constant line."""
    return plot_curves(curves, out, ylabel="success rate", xlabel=xlabel, title=title, constants=controllers,
                       ylim=SUCCESS_YLIM, formats=formats)


def plot_tracking_errors(t: np.ndarray, errors: Mapping[str, tuple], out: str | pathlib.Path, *,
                         translation_label: str = "translation error (%)",
                         rotation_label: str = "rotation error (%)", xlabel: str = "time (s)",
                         title: str | None = None, formats: Sequence[str] = ("png", "svg")) -> list[pathlib.Path]:
    """Two panels over time: ``errors = {label: (translation, rotation)}``, each ``[T]`` or
    ``[episodes, T]`` (median +- standard error over episodes)."""
    fig = Figure(figsize=(10, 4))
    axes = fig.subplots(1, 2)
    for i, (ax, ylabel) in enumerate(zip(axes, (translation_label, rotation_label))):
        _draw_curves(ax, {label: (t, pair[i]) for label, pair in errors.items()})
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    if title:
        fig.suptitle(title)
    return save(fig, out, formats)
