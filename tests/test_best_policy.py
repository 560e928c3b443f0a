"""``train.keep_best`` (rpl_jax.best_policy): each run's best-evaluated policy so far."""

import csv
import types

import numpy as np
import pytest
import yaml

from rpl_jax import config, export
from rpl_jax.best_policy import FOLDER, BestPolicies
from rpl_jax.commands.main import main
from rpl_jax.testing import probe_cli


def fake_state(epoch, seeds=2):
    """A train state whose actor's only leaf holds the epoch number (one row per run)."""
    return types.SimpleNamespace(algo=types.SimpleNamespace(actor={"w": np.full((seeds, 3), float(epoch), np.float32)}),
                                 norm={"mean": np.zeros((seeds, 1), np.float32)})


def saved(run_dir, seed):
    """(epoch, eval_success) from the kept policy's policy.yaml."""
    meta = export.read_meta(str(run_dir / FOLDER / f"seed_{seed}"))
    return meta["epoch"], meta["eval_success"]


def saved_marker(run_dir, seed):
    """What :func:`fake_state` put in the kept actor: the epoch it was exported after."""
    return float(np.load(run_dir / FOLDER / f"seed_{seed}" / export.PARAMS_FILE)["actor/w"][0])


def test_the_best_epoch_is_kept_and_skipped_or_rejected_epochs_are_not(tmp_path):
    cfg = config.load(None, ["train.keep_best=true"], check_env=False)
    nan = float("nan")
    # Per epoch: eval_success and actor_kept of runs (seeds) 7 and 9.
    success = [[0.5, 0.2], [nan, nan], [0.7, 0.9], [0.7, 0.3], [0.6, 0.4]]
    accepted = [[1, 1], [1, 1], [1, 0], [1, 1], [1, 1]]
    keep = BestPolicies(str(tmp_path), cfg, [7, 9])
    for done, (s, a) in enumerate(zip(success, accepted), start=1):
        keep(done, fake_state(done), {"eval_success": np.array(s), "actor_kept": np.array(a, np.float32)})
    assert saved(tmp_path, 7) == (2, 0.7) and saved_marker(tmp_path, 7) == 3  # a tie (epoch 4) keeps the first
    assert saved(tmp_path, 9) == (4, 0.4) and saved_marker(tmp_path, 9) == 5  # epoch 3's 0.9 was rejected
    # A resumed run starts from the exported scores; a sweep point's keeper its slice of the runs.
    again = BestPolicies(str(tmp_path), cfg, [7, 9], resume=True)
    assert again.best == [0.7, 0.4]
    assert again.improved({"eval_success": np.array([0.7, 0.45])}) == {1: 0.45}
    point = BestPolicies(str(tmp_path / "b"), cfg, [9], slice(1, 2))
    point(1, fake_state(1), {"eval_success": np.array([0.9, 0.1])})
    assert saved(tmp_path / "b", 9) == (0, 0.1) and saved_marker(tmp_path / "b", 9) == 1


TINY = probe_cli.tiny_config(epochs=4, checkpoint_every=0, keep_best=True)


@pytest.fixture(scope="module", autouse=True)
def probe_tasks():
    probe_cli.register()


def test_train_keeps_the_policy_of_each_runs_best_epoch(tmp_path, capsys):
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY))
    run = tmp_path / "run"
    assert main(["train", str(path), "--seeds", "2", "--out", str(run)]) == 0
    with open(run / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    best = {}
    for seed in (0, 1):
        scores = [float(r["eval_success"]) for r in rows if r["seed"] == str(seed)]
        e = int(np.argmax(scores))  # the first of equal bests
        assert saved(run, seed) == (e, scores[e])  # the epoch as metrics.csv counts it
        best[seed] = e + 1
    # The kept policy is the one the run held after that epoch: a run stopped there exports it.
    short = tmp_path / "short"
    assert main(["train", str(path), "--seeds", "2", "--out", str(short), "--set", f"train.epochs={best[0]}"]) == 0
    kept = np.load(run / FOLDER / "seed_0" / export.PARAMS_FILE)
    final = np.load(short / "policy" / "seed_0" / export.PARAMS_FILE)
    assert sorted(kept.files) == sorted(final.files)
    for k in kept.files:
        np.testing.assert_array_equal(kept[k], final[k], err_msg=k)
    capsys.readouterr()
    assert main(["eval", str(run / FOLDER), "--episodes", "4"]) == 0
    assert "seed_1: success" in capsys.readouterr().out
