"""What a residual run did, read back from its ``metrics.csv``: the controller's success while
the actor was frozen, when the actor started, the lowest evaluations after that, the final
kept success and the epochs the evaluation guard rejected (``docs/residual_recipe.md``).

``rpl-jax train`` prints :func:`summary_line` at the end of a residual run;
``benchmarks/recipe_table.py`` tabulates :func:`seed_figures` over runs.
"""

from __future__ import annotations

import csv
import math
import os
import statistics
from collections import defaultdict


def _f(row: dict, key: str, default: float = math.nan) -> float:
    value = row.get(key, "")
    try:
        return float(value) if value not in ("", None) else default
    except ValueError:
        return default


def _cumulative_wall(rows: list[dict]) -> list[float]:
    """Seconds since the run started at the end of each row's epoch (``wall_s`` is per epoch)."""
    total, out = 0.0, []
    for r in rows:
        total += _f(r, "wall_s", 0.0)
        out.append(total)
    return out


def seed_figures(rows: list[dict], target: float) -> dict:
    """The figures of one seed from its ``metrics.csv`` rows (sorted by epoch)."""
    rows = sorted(rows, key=lambda r: _f(r, "epoch"))
    success = [_f(r, "eval_success") for r in rows]
    kept = [_f(r, "kept_eval_success", s) for r, s in zip(rows, success)]
    on = [_f(r, "actor_on", 1.0) > 0 for r in rows]
    frozen = [s for s, o in zip(success, on) if not o and not math.isnan(s)]
    start = next((i for i, o in enumerate(on) if o), None)
    after = range(start, len(rows)) if start is not None else range(0)
    finite = lambda xs: [x for x in xs if not math.isnan(x)]  # noqa: E731
    reach = next((i for i, k in enumerate(kept) if not math.isnan(k) and k >= target), None)
    wall = _cumulative_wall(rows)
    return {
        "controller_success": statistics.fmean(frozen) if frozen else None,
        "actor_start_epoch": start,
        "lowest_kept_after_start": min(finite(kept[i] for i in after), default=None),
        "lowest_candidate_after_start": min(finite(success[i] for i in after), default=None),
        "final_kept_success": kept[-1] if rows else None,
        "rejected_epochs": sum(1 for r in rows if _f(r, "actor_kept", 1.0) == 0.0),
        "epochs": len(rows),
        "env_steps_to_target": _f(rows[reach], "env_steps") if reach is not None else None,
        "wall_s_to_target": wall[reach] if reach is not None else None,
    }


def run_seeds(run_dir: str, target: float = 0.95) -> dict:
    """``{seed: seed_figures}`` of a run directory's ``metrics.csv`` (seeds as strings)."""
    by_seed = defaultdict(list)
    with open(os.path.join(run_dir, "metrics.csv")) as f:
        for row in csv.DictReader(f):
            by_seed[row["seed"]].append(row)
    return {s: seed_figures(rows, target) for s, rows in sorted(by_seed.items(), key=lambda kv: int(kv[0]))}


THRESHOLDS = (0.5, 0.9, 0.95)
"""Success levels whose first env steps and wall-clock :func:`seed_table` reports."""


def _reach(rows: list[dict], level: float) -> str:
    for r, wall in zip(rows, _cumulative_wall(rows)):
        k = _f(r, "kept_eval_success", _f(r, "eval_success"))
        if not math.isnan(k) and k >= level:
            return f"{_f(r, 'env_steps'):,.0f} / {wall:.0f} s"
    return "-"


def seed_table(run_dir: str) -> list[str]:
    """Lines of a per-seed table of a run: the controller alone (residual runs: its mean
    evaluation while the actor was frozen), the best and the last evaluation of the kept policy
    (the exported one is the last), and the env steps and cumulative wall-clock at which the kept
    policy first reached each of :data:`THRESHOLDS` (wall-clock since the run started); then one
    line per seed whose exported policy, with an actor epoch kept, ended below its controller."""
    by_seed = defaultdict(list)
    with open(os.path.join(run_dir, "metrics.csv")) as f:
        for row in csv.DictReader(f):
            by_seed[row["seed"]].append(row)
    head = ["seed", "controller", "best (epoch)", "exported"] + [f"to {t:g}: steps / s" for t in THRESHOLDS]
    lines, below = [head], []
    for seed, rows in sorted(by_seed.items(), key=lambda kv: int(kv[0])):
        rows = sorted(rows, key=lambda r: _f(r, "epoch"))
        fig = seed_figures(rows, THRESHOLDS[-1])
        kept = [(_f(r, "kept_eval_success", _f(r, "eval_success")), int(_f(r, "epoch"))) for r in rows]
        kept = [(k, e) for k, e in kept if not math.isnan(k)]
        best = max(kept, key=lambda ke: (ke[0], -ke[1])) if kept else None
        ctrl, final = fig["controller_success"], fig["final_kept_success"]
        has_ctrl = any(_f(r, "actor_on", 1.0) == 0 for r in rows)
        lines.append([seed, f"{ctrl:.3f}" if has_ctrl and ctrl is not None else "-",
                      f"{best[0]:.3f} ({best[1]})" if best else "-",
                      f"{final:.3f}" if final is not None and not math.isnan(final) else "-"]
                     + [_reach(rows, t) for t in THRESHOLDS])
        # A seed that never kept an actor epoch exports its controller: its last evaluation
        # differs from the frozen ones by sampling alone, so it is not flagged.
        changed = any(_f(r, "actor_on", 1.0) == 1 and _f(r, "actor_kept", 1.0) == 1 for r in rows)
        if has_ctrl and changed and ctrl is not None and final is not None and final < ctrl - 1e-9:
            below.append(f"seed {seed}: the exported policy ({final:.3f}) is below its controller alone ({ctrl:.3f})")
    widths = [max(len(str(row[i])) for row in lines) for i in range(len(head))]
    return ["  ".join(str(c).rjust(w) for c, w in zip(row, widths)) for row in lines] + below


def summary_line(run_dir: str) -> str | None:
    """One line comparing the exported (kept) policies with the controller alone; None when the
    log has no frozen epoch to measure the controller by."""
    seeds = list(run_seeds(run_dir).values())
    ctrl = [s["controller_success"] for s in seeds if s["controller_success"] is not None]
    final = [s["final_kept_success"] for s in seeds if s["final_kept_success"] is not None]
    if not ctrl or not final or any(math.isnan(x) for x in final):
        return None
    started = sum(1 for s in seeds if s["actor_start_epoch"] is not None)
    rejected = sum(s["rejected_epochs"] for s in seeds)
    return (f"controller alone {statistics.median(ctrl):.3f}, exported {statistics.median(final):.3f} (medians; "
            f"{min(final):.3f}-{max(final):.3f}); actors started {started}/{len(seeds)}, {rejected} epoch(s) "
            "handed back")
