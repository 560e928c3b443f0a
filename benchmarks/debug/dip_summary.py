"""Per-seed summary of a residual run's dip in eval success once its actor starts, from metrics.csv.

    python benchmarks/debug/dip_summary.py RUN_DIR_OR_METRICS_CSV [...]

For each seed: the epoch the actor started (``actor_start_epoch``: the critic gate opened),
the eval success of the epoch before and after, the lowest 10-epoch mean of eval success after
the start and where it begins, the last 10-epoch mean, and the mean train (exploring) success
while the actor was frozen (``frozen_train``) and over the last 10 epochs. A seed whose actor
never started shows its frozen epochs only.
"""

import csv
import os
import sys


def rows_by_seed(path):
    if os.path.isdir(path):
        path = os.path.join(path, "metrics.csv")
    seeds = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            seeds.setdefault(int(row["seed"]), []).append(row)
    return seeds


def summary(rows):
    rows = sorted(rows, key=lambda r: int(float(r["epoch"])))
    ev = [float(r["eval_success"]) for r in rows]
    tr = [float(r["train_success"]) for r in rows]
    start = next((int(float(r["actor_start_epoch"])) for r in rows if float(r["actor_start_epoch"]) >= 0), None)
    mean = lambda xs: sum(xs) / len(xs) if xs else float("nan")  # noqa: E731
    out = {"epochs": len(rows), "start": start, "last10": mean(ev[-10:])}
    if start is None:
        out.update(frozen_train=mean(tr))
        return out
    windows = [(mean(ev[i:i + 10]), i) for i in range(start, max(start + 1, len(ev) - 9))]
    low, at = min(windows)
    out.update(before=ev[start - 1] if start > 0 else float("nan"), after=ev[start] if start < len(ev) else float("nan"),
               low10=low, low10_at=at, frozen_train=mean(tr[:start]), train_last10=mean(tr[-10:]))
    return out


if __name__ == "__main__":
    for path in sys.argv[1:]:
        for seed, rows in sorted(rows_by_seed(path).items()):
            s = summary(rows)
            print(path, f"seed {seed}", " ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}" for k, v in s.items()))
