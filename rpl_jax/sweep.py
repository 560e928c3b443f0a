"""Sweeps (``rpl-jax sweep SWEEP.yaml``): a grid of configs x seeds, one vmapped call per group.

A sweep file::

    base: ddpg.yaml            # config file, relative to the sweep file
    set: {train.epochs: 4}     # optional dotted overrides of the base
    seeds: 2                   # seeds per grid point: train.seed, train.seed + 1, ...
    grid:                      # dotted key -> values; every combination is a point
      algo.actor_lr: [1.0e-3, 3.0e-4]
      algo.hidden: [64, 128]

``base:`` is required (a sweep varies a config), and a grid may have at most
:data:`MAX_POINTS` (10,000) points: a larger one is refused with one error naming its count.

Points that differ only in traced coefficients (:data:`rpl_jax.config.TRACED_KEYS`, the
``HParams``) and seeds form a group: its runs (points x seeds) are initialised and trained
by ONE jitted, vmapped call per epoch. Keys that change shapes or the compiled structure
(``algo.hidden``, ``train.num_envs``, ``algo.name`` ...) split the grid into groups, run one
after another. Every point gets its own run directory ``OUT/<point name>/`` (the layout of
:mod:`rpl_jax.runner`, seeds as rows), and ``OUT/summary.csv`` has each run's last epoch.
Sweeps write no checkpoints.
"""

from __future__ import annotations

import collections
import csv
import dataclasses
import itertools
import json
import math
import os
import shutil
import time
from typing import Any

import numpy as np

from envs.validation import check_seeds, did_you_mean, shown
from rpl_jax import config as config_lib
from rpl_jax import runner
from rpl_jax.best_policy import BestPolicies
from rpl_jax.config import Config
from rpl_jax.export import export_policies
from rpl_jax.loading import make_task
from rpl_jax.runner import epoch_line

FIELDS = ("base", "set", "seeds", "grid")
MAX_POINTS = 10_000
"""The most grid points a sweep file may have: each point is a run directory and a config to
validate (a grid of a few lists of a few dozen values each passes it; a larger one is a typo or
several sweeps)."""
# The longest file name most file systems take (NAME_MAX of ext4, XFS, btrfs, APFS, NTFS...):
# a point's run directory is named after its grid values, so it must fit.
NAME_MAX = 255


@dataclasses.dataclass(frozen=True)
class Point:
    """One grid point: its directory name, grid values and resolved config."""

    name: str
    values: dict
    cfg: Config


@dataclasses.dataclass(frozen=True)
class Sweep:
    points: list
    seeds: int

    def groups(self) -> list[list[Point]]:
        """Points sharing :func:`rpl_jax.config.static_config` and the run keys, in grid order."""
        groups: dict[str, list[Point]] = {}
        for p in self.points:
            run_keys = config_lib.RUN_KEYS + config_lib.PLACEMENT_KEYS
            key = {**config_lib.static_config(p.cfg), **{k: config_lib.flat(p.cfg)[k] for k in run_keys}}
            groups.setdefault(json.dumps(key, sort_keys=True, default=repr), []).append(p)
        return list(groups.values())


def _point_name(values: dict) -> str:
    if not values:
        return "base"
    # The key's last name; a key of a nested section of the schema keeps its section (her.k).
    short = [".".join(k.split(".")[-2:]) if k in config_lib.SPECS and k.count(".") == 2 else k.split(".")[-1]
             for k in values]
    parts = []
    for (key, value), s in zip(values.items(), short):
        label = s if short.count(s) == 1 else key
        parts.append(f"{label}={value}".replace(" ", "").replace("/", "_"))
    return ",".join(parts)


def folder_name_error(name: str) -> str | None:
    """Why ``name`` cannot be a run directory's name (too long, or a NUL: :func:`_point_name`
    already replaces '/'), or None."""
    size = len(name.encode("utf-8", "surrogateescape"))
    if size > NAME_MAX:
        return (f"its run directory name is {size} bytes, over the {NAME_MAX}-byte limit of a file name; shorten "
                "the grid's values (or keys: the name is KEY=VALUE,... of the point's grid values)")
    if "\0" in name:
        return "its run directory name contains '\\x00', which a file name may not; change the grid values"
    return None


def _read_fields(path: str, raw: dict, errors: list[str]) -> tuple[Any, dict, Any, dict]:
    """The sweep file's ``base:`` (read), ``set:``, ``seeds:`` and ``grid:``, each problem
    appended to ``errors`` (a bad ``set:`` or ``grid:`` is then empty)."""
    errors += [f"{k}: unknown sweep key{did_you_mean(k, FIELDS)}; valid: {', '.join(FIELDS)}" for k in raw if k not in FIELDS]
    base = raw.get("base")
    base_raw: Any = {}
    if base is None:
        errors.append("base: missing; a sweep names the config it varies (base: CONFIG.yaml, relative to the sweep file)")
    elif not isinstance(base, str):
        errors.append(f"base: expected a config path, got {shown(base)}")
    else:
        try:
            base_raw = config_lib.read_config(os.path.join(os.path.dirname(path), base))
        except ValueError as e:
            errors.append(f"base: {e}")
    overrides = raw.get("set") or {}
    if not isinstance(overrides, dict):
        errors.append(f"set: expected a mapping of dotted keys to values, got {shown(overrides)}")
        overrides = {}
    seeds = raw.get("seeds", 1)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds <= 0:
        errors.append(f"seeds: must be a positive integer, got {shown(seeds)}")
    grid = raw.get("grid") or {}
    if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
        errors.append(f"grid: expected a mapping of dotted keys to non-empty lists, got {shown(grid)}")
        grid = {}
    return base_raw, overrides, seeds, grid


def _expand_grid(path: str, base_raw: Any, overrides: dict, grid: dict, errors: list[str]) -> list[Point]:
    """Every combination of the grid's values as a :class:`Point` of the base config with
    ``set:`` and the point's values applied; a grid over :data:`MAX_POINTS` raises at once,
    other problems are appended to ``errors`` (each config error once)."""
    count = math.prod(len(v) for v in grid.values())
    if count > MAX_POINTS:
        sizes = " x ".join(str(len(v)) for v in grid.values())
        raise ValueError(f"{path}: grid: {count:,} points ({sizes}), more than a sweep may have ({MAX_POINTS:,}); "
                         "split it into several sweep files")
    points, seen = [], set()
    for combo in itertools.product(*grid.values()):
        values = dict(zip(grid, combo))
        name = _point_name(values)
        folder_error = folder_name_error(name)
        if folder_error:
            errors.append(f"grid point {shown(name)}: {folder_error}")
        items = [f"{k}={json.dumps(v)}" for k, v in {**overrides, **values}.items()]
        try:
            points.append(Point(name, values, config_lib.resolve(base_raw, items)))
        except ValueError as e:
            for msg in error_lines(e):
                if msg not in seen:
                    seen.add(msg)
                    errors.append(f"{name}: {msg}")
    return points


def _check_points(points: list[Point], seeds: Any, errors: list[str]) -> None:
    """Appends to ``errors`` a point whose seeds are out of range and points that share a name."""
    for p in points:
        try:
            check_seeds(p.cfg.train.seed, seeds if isinstance(seeds, int) and seeds > 0 else 1)
        except ValueError as e:
            errors.append(f"{p.name}: {e}")
    for name, count in sorted(collections.Counter(p.name for p in points).items()):
        if count > 1:
            errors.append(f"grid: {count} points are named {shown(name)} (equal values written differently, "
                          "e.g. 0.001 and 1.0e-3) and would share one run directory; list each value once")


def load_sweep(path: str) -> Sweep:
    """Reads and validates a sweep file and every point's config; one ``ValueError`` lists
    every problem (the task options of each point are not built here). A file without
    ``base:`` is refused, and so is a grid of more than :data:`MAX_POINTS` points (before any
    point is made)."""
    raw = config_lib.read_yaml(path)
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: a sweep must be a mapping with keys {', '.join(FIELDS)}")
    errors: list[str] = []
    base_raw, overrides, seeds, grid = _read_fields(path, raw, errors)
    points = _expand_grid(path, base_raw, overrides, grid, errors)
    _check_points(points, seeds, errors)
    if errors:
        raise ValueError(f"{len(errors)} sweep error(s) in {path}:\n  " + "\n  ".join(errors))
    return Sweep(points=points, seeds=seeds)


def error_lines(e: ValueError) -> list[str]:
    """The messages of a config error: the lines under its "N config error(s):" header, or
    the error itself when it is one line."""
    lines = [line.strip() for line in str(e).splitlines()]
    return lines[1:] if len(lines) > 1 else lines


def run_sweep(sweep_file: str, out: str | None = None) -> int:
    """Runs the sweep of ``sweep_file`` (see the module docstring) into ``out`` (default
    ``runs/<sweep name>-<time>``, claimed as a run directory): every group's task built and
    config checked before anything compiles. Returns 0, or :data:`rpl_jax.runner.INTERRUPTED`."""
    # jax comes with the training loop, when a sweep runs: reading and checking a sweep file
    # (load_sweep) imports no physics and no backend.
    from rpl_jax.train import make_setup

    sweep = load_sweep(sweep_file)
    groups = sweep.groups()
    # Every group's task is built (and its options validated), and its config checked against
    # the task (make_setup: buffer, HER, device layout), before anything compiles.
    built, errors = [], []
    for group in groups:
        try:
            built.append(make_task(group[0].cfg.env))
        except (ValueError, TypeError) as e:
            errors.append(f"{group[0].name}: env.overrides: {e}")
            continue
        try:
            make_setup(group[0].cfg, *built[-1])
        except ValueError as e:
            errors.extend(f"{group[0].name}: {msg}" for msg in error_lines(e))
    if errors:
        raise ValueError(f"{len(errors)} sweep error(s) in {sweep_file}:\n  " + "\n  ".join(errors))

    out = out or os.path.join(
        "runs", f"{os.path.splitext(os.path.basename(sweep_file))[0]}-{time.strftime('%Y%m%d-%H%M%S')}")
    with runner.claim_run_dir(out):
        return _run_groups(sweep_file, sweep, groups, built, out)


def _group_runs(group: list[Point], n_seeds: int, action_size: int) -> tuple[list[int], Any]:
    """A group's runs, point by point and ``n_seeds`` seeds each: their seeds and their
    stacked ``HParams`` (a leading run axis)."""
    import jax

    seeds = [p.cfg.train.seed + i for p in group for i in range(n_seeds)]
    hps = [config_lib.hparams(p.cfg, action_size) for p in group for _ in range(n_seeds)]
    return seeds, jax.tree_util.tree_map(lambda *x: jax.numpy.stack(x), *hps)


def _open_points(out: str, group: list[Point], seeds: list[int], n_seeds: int) -> tuple[list, list]:
    """Each point's run directory ``OUT/<point name>/`` with its ``config.yaml``: the
    ``(RunLog, slice of the run axis)`` pairs, and a :class:`BestPolicies` per point with
    ``train.keep_best``."""
    logs, keepers = [], []
    for pi, p in enumerate(group):
        run_dir = os.path.join(out, p.name)
        runner.write_config(run_dir, p.cfg)
        part = slice(pi * n_seeds, (pi + 1) * n_seeds)
        logs.append((runner.RunLog(run_dir, seeds[part]), part))
        if p.cfg.train.keep_best:
            keepers.append(BestPolicies(run_dir, p.cfg, seeds[part], part))
    return logs, keepers


def _run_groups(sweep_file: str, sweep: Sweep, groups, built, out: str) -> int:
    """``run_sweep`` after its checks, with the sweep directory claimed: the groups, one
    compiled call each, then ``summary.csv``."""
    from rpl_jax.train import make_train

    shutil.copyfile(sweep_file, os.path.join(out, "sweep.yaml"))
    summary = []
    for gi, (group, (env, ctrl)) in enumerate(zip(groups, built)):
        cfg = group[0].cfg
        trainer = make_train(cfg, env, ctrl)
        seeds, hp = _group_runs(group, sweep.seeds, env.action_size)
        print(f"group {gi + 1}/{len(groups)}: {len(group)} point(s) x {sweep.seeds} seed(s) = {len(seeds)} runs "
              f"in one call: {', '.join(p.name for p in group)}", flush=True)
        logs, keepers = _open_points(out, group, seeds, sweep.seeds)
        steps = trainer.setup.steps_per_epoch

        def keep_best(done, ts, metrics):
            for keep in keepers:
                keep(done, ts, metrics)

        try:
            ts, done, interrupted = runner.run_epochs(
                trainer.epoch, trainer.init(seeds, hp), start=0, epochs=cfg.train.epochs, logs=logs,
                steps_per_epoch=steps, progress=runner.Progress(cfg.train.epochs),
                line=epoch_line(steps, trainer.setup.updates_per_epoch),
                after_epoch=keep_best if keepers else None)
        finally:
            for log, _ in logs:
                log.close()
        for (log, part), p in zip(logs, group):
            if done:  # a group stopped by SIGTERM / SIGINT exports what it has, as `train` does
                export_policies(log.run_dir, p.cfg, ts, seeds[part], done, part)
                summary += [{"run": p.name, "seed": seed, **p.values} for seed in seeds[part]]
        if interrupted:
            _write_summary(out, summary, [p.name for p in sweep.points])
            print(f"stopped in group {gi + 1} after epoch {done - 1} (sweeps are not checkpointed); the runs so far "
                  f"are exported and in {out}/summary.csv", flush=True)
            return runner.INTERRUPTED
    rows = _write_summary(out, summary, [p.name for p in sweep.points])
    print(f"sweep done: {len(sweep.points)} point(s) in {len(groups)} group(s); see {out}/summary.csv")
    best = best_point(rows)
    if best:
        print(best)
    return 0


def best_point(rows: list[dict]) -> str | None:
    """One line naming the point whose last evaluation was best (the median over its seeds of
    the kept policy's success where the runs have one, else of ``eval_success``; ties: the
    first point), or None when no run was evaluated."""
    by_point: dict[str, list[float]] = {}
    for r in rows:
        v = r.get("kept_eval_success", r.get("eval_success"))
        if v is not None and np.isfinite(v):
            by_point.setdefault(r["run"], []).append(float(v))
    if not by_point:
        return None
    medians = {name: float(np.median(v)) for name, v in by_point.items()}
    name = max(medians, key=lambda n: (medians[n], -list(medians).index(n)))
    return (f"best point: {name}, median final success {medians[name]:.3f} over {len(by_point[name])} seed(s) "
            f"(next: {', '.join(f'{n} {m:.3f}' for n, m in sorted(medians.items(), key=lambda x: -x[1])[1:3]) or 'none'})")


def _write_summary(out: str, rows: list[dict], names: list[str]) -> list[dict]:
    """``summary.csv``: each run's grid values and the last epoch's metrics; returns the rows."""
    from rpl_jax.plots import read_metrics  # plots needs matplotlib (the `plot` extra); a sweep does not

    for row in rows:
        m = read_metrics(os.path.join(out, row["run"], runner.METRICS_FILE))
        mine = np.flatnonzero(m["seed"] == row["seed"])
        last = mine[np.argmax(m["epoch"][mine])]
        row.update({k: float(v[last]) for k, v in m.items() if k not in ("seed", "wall_s")})
    rows.sort(key=lambda r: (names.index(r["run"]), r["seed"]))
    fields = list(dict.fromkeys(k for r in rows for k in r))
    with open(os.path.join(out, "summary.csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    return rows

