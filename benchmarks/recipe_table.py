"""What the residual recipe did in each run: the controller's success while the actor was
frozen, when the actor started, the lowest evaluation after that (of the kept policy and of
the epochs' own candidates), the final kept success, how many actor epochs the guard
rejected, and the env steps and wall-clock at which the kept policy first reached a target.

    python benchmarks/recipe_table.py RUN_DIR [RUN_DIR ...] [--target 0.95] [--json OUT.json]

RUN_DIR is an ``rpl-jax train --out`` folder (its ``metrics.csv``). One row per run, medians
over its seeds (the lowest evaluations: the lowest seed), as a markdown table on stdout;
``--json`` also writes every seed's figures. Runs from before the recipe (no
``kept_eval_success`` column) count every epoch as kept.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys

from rpl_jax.run_summary import run_seeds


def run_figures(run_dir: str, target: float) -> dict:
    return {"run": run_dir, "target": target, "seeds": run_seeds(run_dir, target)}


def _median(values):
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


def summary(fig: dict) -> dict:
    s = list(fig["seeds"].values())
    lows = [x["lowest_kept_after_start"] for x in s if x["lowest_kept_after_start"] is not None]
    cands = [x["lowest_candidate_after_start"] for x in s if x["lowest_candidate_after_start"] is not None]
    return {
        "seeds": len(s),
        "controller_success": _median(x["controller_success"] for x in s),
        "started": sum(1 for x in s if x["actor_start_epoch"] is not None),
        "start_epochs": [x["actor_start_epoch"] for x in s],
        "lowest_kept_after_start": min(lows) if lows else None,
        "lowest_candidate_after_start": min(cands) if cands else None,
        "final_kept_success": _median(x["final_kept_success"] for x in s),
        "final_kept_range": [min(x["final_kept_success"] for x in s), max(x["final_kept_success"] for x in s)],
        "rejected_epochs": sum(x["rejected_epochs"] for x in s),
        "reached_target": sum(1 for x in s if x["env_steps_to_target"] is not None),
        "env_steps_to_target": _median(x["env_steps_to_target"] for x in s),
        "wall_s_to_target": _median(x["wall_s_to_target"] for x in s),
    }


def _cell(v, fmt="{:.2f}"):
    return "-" if v is None else fmt.format(v)


def table(figs: list[dict]) -> str:
    target = figs[0]["target"] if figs else 0.95
    head = ("| run | seeds | controller (frozen epochs) | actor starts (epoch per seed) | lowest kept after start "
            "| lowest candidate after start | final kept, median (range) | rejected epochs "
            f"| env steps to {target:g} (median) | wall-clock to {target:g} (median) |")
    lines = [head, "| " + " | ".join(["---"] * 10) + " |"]
    for fig in figs:
        m = summary(fig)
        starts = ", ".join("never" if e is None else str(e) for e in m["start_epochs"])
        lo, hi = m["final_kept_range"]
        lines.append(
            f"| {os.path.basename(os.path.normpath(fig['run']))} | {m['seeds']} | {_cell(m['controller_success'])} "
            f"| {starts} | {_cell(m['lowest_kept_after_start'])} | {_cell(m['lowest_candidate_after_start'])} "
            f"| {_cell(m['final_kept_success'])} ({lo:.2f}-{hi:.2f}) | {m['rejected_epochs']} "
            f"| {_cell(m['env_steps_to_target'], '{:,.0f}')} ({m['reached_target']}/{m['seeds']}) "
            f"| {_cell(m['wall_s_to_target'], '{:.1f} s')} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", help="rpl-jax train --out folders")
    p.add_argument("--target", type=float, default=0.95, help="success the kept policy must reach (default 0.95)")
    p.add_argument("--json", help="also write every seed's figures here")
    a = p.parse_args(argv)
    if not 0.0 <= a.target <= 1.0:
        p.error(f"--target must be a success rate in [0, 1], got {a.target}")
    missing = [r for r in a.runs if not os.path.isfile(os.path.join(r, "metrics.csv"))]
    if missing:
        p.error(f"no metrics.csv in: {', '.join(missing)}")
    figs = [run_figures(r, a.target) for r in a.runs]
    print(table(figs))
    if a.json:
        with open(a.json, "w") as f:
            json.dump([dict(fig, summary=summary(fig)) for fig in figs], f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
