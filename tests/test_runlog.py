"""metrics.csv and TensorBoard across a resume: the rows before the checkpoint are kept (a row
that a kill cut short is left out), rewritten in one rename, and later rows append to them."""

import csv
import math
import os

import numpy as np
import pytest

from rpl_jax import runner


def rows(run_dir):
    with open(os.path.join(run_dir, runner.METRICS_FILE), newline="") as f:
        return list(csv.DictReader(f))


def epoch_metrics(epoch, steps=10):
    return {"epoch": np.array([epoch, epoch], np.float32), "env_steps": np.array([(epoch + 1) * steps] * 2, np.float32),
            "eval_success": np.array([0.1 * epoch, 0.2 * epoch], np.float32)}


def test_resume_keeps_the_complete_earlier_rows_and_appends(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "_summary_writer", lambda: None)
    run_dir = str(tmp_path / "run")
    log = runner.RunLog(run_dir, [3, 4])
    for e in range(3):
        log.write(epoch_metrics(e), wall_s=float(e))
    log.close()
    with open(os.path.join(run_dir, runner.METRICS_FILE), "a") as f:
        f.write("3,3.000,3.0")  # a row a kill cut short (SIGKILL mid-write)
    log = runner.RunLog(run_dir, [3, 4], resume_epoch=2, steps_per_epoch=10)
    assert [(r["seed"], float(r["epoch"])) for r in rows(run_dir)] == [("3", 0), ("4", 0), ("3", 1), ("4", 1)]
    log.write(epoch_metrics(2), wall_s=2.0)
    log.close()
    got = rows(run_dir)
    assert [float(r["epoch"]) for r in got] == [0, 0, 1, 1, 2, 2]
    assert all(None not in r.values() for r in got) and list(got[0]) == ["seed", "wall_s", "env_steps", "epoch",
                                                                       "eval_success"]
    assert not os.path.exists(os.path.join(run_dir, runner.METRICS_FILE + ".tmp"))


def test_resume_drops_tensorboard_events_after_the_last_kept_epoch_only(tmp_path, monkeypatch):
    made = []

    class Writer:
        def __init__(self, path, purge_step=None):
            made.append(purge_step)

        def close(self):
            pass

    monkeypatch.setattr(runner, "_summary_writer", lambda: Writer)
    runner.RunLog(str(tmp_path / "run"), [0], resume_epoch=2, steps_per_epoch=10).close()
    # Epoch 1 (the last kept) logged at env_steps (1 + 1) * 10 = 20; purge_step drops steps >= it.
    assert made == [21]


def test_find_policies_orders_seeds_numerically_and_keeps_other_names(tmp_path):
    from rpl_jax.export import POLICY_FILE, find_policies

    for name in ("seed_10", "seed_x", "seed_2"):
        (tmp_path / name).mkdir()
        (tmp_path / name / POLICY_FILE).write_text("format: 0\n")
    assert [os.path.basename(p) for p in find_policies(str(tmp_path))] == ["seed_2", "seed_10", "seed_x"]


def test_a_claimed_run_dir_refuses_a_second_claim_and_is_free_after(tmp_path):
    import multiprocessing
    import pytest

    d = str(tmp_path / "run")
    with runner.claim_run_dir(d) as lock:
        assert open(lock).read().strip() == str(os.getpid())
        with pytest.raises(ValueError, match=rf"pid {os.getpid()}\) is training in this directory"):
            with runner.claim_run_dir(d):
                pass
        # Another process too (flock is per open file, so this holds across processes as well).
        ctx = multiprocessing.get_context("spawn")
        with ctx.Pool(1) as pool:
            assert "is training in this directory" in pool.apply(_try_claim, (d,))
    assert not os.path.exists(lock)  # removed on exit, the directory left as it was
    with runner.claim_run_dir(d):
        pass


def _try_claim(d):
    try:
        with runner.claim_run_dir(d):
            return "claimed"
    except ValueError as e:
        return str(e)


def test_a_live_run_before_its_first_checkpoint_is_named_not_called_stopped(tmp_path, capsys):
    import yaml

    from rpl_jax.commands.main import main
    from rpl_jax.testing import probe_cli

    probe_cli.register()
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(probe_cli.tiny_config()))
    d = str(tmp_path / "run")
    with runner.claim_run_dir(d):  # a trainer compiling its first epoch: no checkpoint yet
        assert runner.lock_holder(d) == str(os.getpid())
        for argv in (["train", "--resume", d], ["train", str(cfg), "--out", d]):
            assert main(argv) == 2
            err = capsys.readouterr().err
            assert f"another process (pid {os.getpid()}) is training in this directory" in err, err
            assert "remove it" not in err and "stopped before" not in err
    assert runner.lock_holder(d) is None


def test_deleting_the_lock_file_does_not_let_a_second_trainer_in(tmp_path):
    import pytest

    d = str(tmp_path / "run")
    with runner.claim_run_dir(d) as lock:
        os.unlink(lock)
        with pytest.raises(ValueError, match=r"another process \(pid unknown\) is training in this directory"):
            with runner.claim_run_dir(d):
                pass
        assert runner.lock_holder(d) == "unknown"
    with runner.claim_run_dir(d):  # free again once the holder is done
        pass


def test_a_run_that_fails_before_producing_anything_leaves_no_directory(tmp_path):
    import pytest

    d = tmp_path / "run"
    with pytest.raises(RuntimeError, match="out of memory"):
        with runner.claim_run_dir(str(d)):
            (d / "config.yaml").write_text("env: {}\n")
            (d / "metrics.csv").write_text("seed,epoch\n")
            (d / "tb").mkdir()
            (d / "checkpoints").mkdir()
            raise RuntimeError("out of memory")
    assert not d.exists()  # the same --out works again
    # A logged epoch, or a directory the call did not make, is left as it is.
    with pytest.raises(RuntimeError):
        with runner.claim_run_dir(str(d)):
            (d / "metrics.csv").write_text("seed,epoch\n0,0\n")
            raise RuntimeError("later")
    assert (d / "metrics.csv").exists()
    (d / "metrics.csv").write_text("seed,epoch\n")
    with pytest.raises(RuntimeError):
        with runner.claim_run_dir(str(d)):
            raise RuntimeError("resumed")
    assert (d / "metrics.csv").exists()


def test_the_eta_leaves_out_the_first_epoch_and_its_compile():
    p = runner.Progress(10)
    assert math.isnan(p.eta(1, now=100.0))  # the first epoch, compile included: no estimate
    assert p.eta(3, now=110.0) == pytest.approx(5.0 * 7)  # 2 epochs in 10 s, 7 left
    assert math.isnan(runner.Progress(10).eta(0, now=0.0))
