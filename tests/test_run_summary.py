"""rpl_jax.run_summary: what a residual run did, read back from its metrics.csv."""

import csv

import pytest

from rpl_jax.run_summary import run_seeds, summary_line

FIELDS = ["seed", "epoch", "env_steps", "wall_s", "eval_success", "kept_eval_success", "actor_on", "actor_kept"]
# seed 0: frozen at 0.8 / 0.9, then an epoch handed back (candidate 0.1), then a kept 0.97.
# seed 1: never starts.
ROWS = [
    (0, 0, 100, 1.0, 0.8, 0.8, 0, 1), (0, 1, 200, 2.0, 0.9, 0.9, 0, 1), (0, 2, 300, 3.0, 0.1, 0.9, 1, 0),
    (0, 3, 400, 4.0, 0.97, 0.97, 1, 1),
    (1, 0, 100, 1.0, 0.5, 0.5, 0, 1), (1, 1, 200, 2.0, 0.6, 0.6, 0, 1), (1, 2, 300, 3.0, 0.7, 0.7, 0, 1),
    (1, 3, 400, 4.0, 0.6, 0.6, 0, 1),
]


@pytest.fixture
def run_dir(tmp_path):
    with open(tmp_path / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(FIELDS)
        w.writerows(ROWS)
    return str(tmp_path)


def test_seed_figures(run_dir):
    s0, s1 = run_seeds(run_dir, target=0.95).values()
    assert s0["controller_success"] == pytest.approx(0.85)
    assert s0["actor_start_epoch"] == 2 and s0["rejected_epochs"] == 1
    assert s0["lowest_kept_after_start"] == 0.9 and s0["lowest_candidate_after_start"] == 0.1
    assert s0["final_kept_success"] == 0.97 and s0["env_steps_to_target"] == 400
    assert s0["wall_s_to_target"] == 1.0 + 2.0 + 3.0 + 4.0  # wall_s is per epoch
    assert s1["actor_start_epoch"] is None and s1["lowest_kept_after_start"] is None
    assert s1["controller_success"] == pytest.approx(0.6) and s1["env_steps_to_target"] is None


def test_summary_line_compares_the_exported_policies_with_the_controller(run_dir):
    line = summary_line(run_dir)
    assert line == ("controller alone 0.725, exported 0.785 (medians; 0.600-0.970); actors started 1/2, "
                    "1 epoch(s) handed back")


def test_a_run_with_several_policies_names_the_one_it_uses(tmp_path):
    from rpl_jax.export import POLICY_FILE, pick_policy

    for seed in (0, 1):
        (tmp_path / "policy" / f"seed_{seed}").mkdir(parents=True)
        (tmp_path / "policy" / f"seed_{seed}" / POLICY_FILE).write_text("format: 1\n")
    # No log: the first seed, and a line saying so.
    path, why = pick_policy(str(tmp_path))
    assert path.endswith("seed_0") and "no metrics.csv to choose by" in why and "seed_N" in why
    with open(tmp_path / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(FIELDS)
        w.writerows(r for r in ROWS)  # seed 0 ends at a kept 0.97, seed 1 at 0.6
    path, why = pick_policy(str(tmp_path))
    assert path.endswith("seed_0") and "best last evaluation (0.970)" in why
    rows = [(0, 3, 400, 4.0, 0.5, 0.5, 1, 1), (1, 3, 400, 4.0, 0.9, 0.9, 0, 1)]
    with open(tmp_path / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(FIELDS)
        w.writerows(rows)
    for where in (tmp_path, tmp_path / "policy"):  # the run, or its policy folder
        path, why = pick_policy(str(where))
        assert path.endswith("seed_1") and "using seed_1" in why, why
    assert pick_policy(str(tmp_path / "policy" / "seed_1")) == (str(tmp_path / "policy" / "seed_1"), None)


def test_the_seed_table_says_plainly_when_a_policy_ends_below_its_controller(run_dir, tmp_path):
    from rpl_jax.run_summary import seed_table

    lines = seed_table(run_dir)
    assert lines[0].split()[:4] == ["seed", "controller", "best", "(epoch)"]
    assert lines[1].split()[:5] == ["0", "0.850", "0.970", "(3)", "0.970"]
    assert "400 / 10 s" in lines[1] and lines[2].split()[-1] == "-"  # seed 1 never reached 0.95
    assert len(lines) == 3  # no seed ended below its controller
    worse = tmp_path / "worse"
    worse.mkdir()
    with open(worse / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(FIELDS)
        w.writerows([(0, 0, 100, 1.0, 0.8, 0.8, 0, 1), (0, 1, 200, 1.0, 0.4, 0.4, 1, 1)])
    assert seed_table(str(worse))[-1] == "seed 0: the exported policy (0.400) is below its controller alone (0.800)"
    # Never kept an actor epoch (frozen throughout, or every actor epoch handed back): the
    # exported policy is the controller, and a lower last evaluation is sampling, not a loss.
    for rows in ([(0, 0, 100, 1.0, 0.8, 0.8, 0, 1), (0, 1, 200, 1.0, 0.7, 0.7, 0, 1)],
                 [(0, 0, 100, 1.0, 0.8, 0.8, 0, 1), (0, 1, 200, 1.0, 0.4, 0.7, 1, 0)]):
        with open(worse / "metrics.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(FIELDS)
            w.writerows(rows)
        assert len(seed_table(str(worse))) == 2, seed_table(str(worse))
