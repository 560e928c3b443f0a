"""benchmarks/report.py --time-to: first epoch at a success threshold, single or windowed."""

import csv
import importlib.util
import math
import os

HERE = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location("report", os.path.join(HERE, "..", "benchmarks", "report.py"))
report = importlib.util.module_from_spec(spec)
spec.loader.exec_module(report)


def rows(successes):
    return [{"epoch": float(i), "env_steps": 100.0 * (i + 1), "wall_s": 10.0 if i == 0 else 1.0, "eval_success": s}
            for i, s in enumerate(successes)]


def test_single_epoch_and_window():
    r = rows([0.2, 0.96, 0.5, 0.95, 0.97, 0.99])
    assert report.first_hits(r, 0.95) == (200.0, 11.0, 2.0)  # the lucky epoch 1
    steps, wall, _ = report.first_hits(r, 0.95, window=3)  # epochs 3-5 average 0.97
    assert steps == 600.0 and wall == 15.0
    assert report.first_hits(r, 0.999, window=2) == (math.inf, math.inf, math.inf)


def test_skipped_evaluations_do_not_count(tmp_path):
    r = rows([0.9, math.nan, 1.0, math.nan, 1.0])
    # window 2 over evaluated epochs only: (0.9 + 1.0) / 2 = 0.95 at epoch 2
    assert report.first_hits(r, 0.95, window=2)[0] == 300.0
    path = tmp_path / "metrics.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["seed", "epoch", "env_steps", "wall_s", "eval_success"])
        w.writeheader()
        for x in r:
            w.writerow(dict(x, seed=0))
    (out,) = report.time_to_rows(str(path), [0.95], window=2)
    assert out["env_steps"] == 300.0 and out["best"] == 1.0 and out["reached"] == 1
