"""What a residual run did, read back from its ``metrics.csv``: the controller's success while
the actor was frozen, when the actor started, the lowest evaluations after that, the final
kept success and the epochs the critic guard rejected (``docs/residual_recipe.md``).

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
    return {
        "controller_success": statistics.fmean(frozen) if frozen else None,
        "actor_start_epoch": start,
        "lowest_kept_after_start": min(finite(kept[i] for i in after), default=None),
        "lowest_candidate_after_start": min(finite(success[i] for i in after), default=None),
        "final_kept_success": kept[-1] if rows else None,
        "rejected_epochs": sum(1 for r in rows if _f(r, "actor_kept", 1.0) == 0.0),
        "epochs": len(rows),
        "env_steps_to_target": _f(rows[reach], "env_steps") if reach is not None else None,
        "wall_s_to_target": _f(rows[reach], "wall_s") if reach is not None else None,
    }


def run_seeds(run_dir: str, target: float = 0.95) -> dict:
    """``{seed: seed_figures}`` of a run directory's ``metrics.csv`` (seeds as strings)."""
    by_seed = defaultdict(list)
    with open(os.path.join(run_dir, "metrics.csv")) as f:
        for row in csv.DictReader(f):
            by_seed[row["seed"]].append(row)
    return {s: seed_figures(rows, target) for s, rows in sorted(by_seed.items(), key=lambda kv: int(kv[0]))}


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
    return (f"controller alone {statistics.median(ctrl):.3f} (median over the frozen epochs); exported policies "
            f"{statistics.median(final):.3f} (median, {min(final):.3f}-{max(final):.3f}); actors started on "
            f"{started} of {len(seeds)} run(s), {rejected} actor epoch(s) handed back by the critic guard")
