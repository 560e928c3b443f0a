"""Faults injected into a run and its files: a damaged newest checkpoint (refused naming the
next-older intact one, or skipped with --resume-from-older), a kill right after a checkpoint
(TensorBoard keeps every epoch), damaged metrics.csv and config.yaml on resume (one error naming
the file, before any training), the clean stderr of a damaged resume, and physics that blows up
to huge finite values (reset and counted like NaN)."""

import glob
import os
import shutil
import struct
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import yaml

from rpl_jax import checkpoint, runner
from rpl_jax.commands.main import main
from rpl_jax.testing import probe_cli

EPOCHS = 3
STEPS = 80  # env steps per epoch of probe_cli.tiny_config: 2 cycles x 4 envs x T = 10


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A finished 3-epoch run (checkpoints 2 and 3 kept) and a copy of it as a kill right after
    checkpoint 2 left it (the directory copied once that checkpoint was committed)."""
    probe_cli.register()
    tmp = tmp_path_factory.mktemp("faults")
    path = tmp / "tiny.yaml"
    path.write_text(yaml.safe_dump(probe_cli.tiny_config(epochs=EPOCHS)))
    out, killed = tmp / "run", tmp / "killed"
    save = checkpoint.Checkpointer.save

    def save_then_copy(self, epoch, ts):
        save(self, epoch, ts)
        if epoch == 2:
            self.manager.wait_until_finished()
            shutil.copytree(out, killed)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(checkpoint.Checkpointer, "save", save_then_copy)
        assert main(["train", str(path), "--out", str(out)]) == 0
    return out, killed


def copy_of(run_dir, tmp_path, name="copy"):
    target = tmp_path / name
    shutil.copytree(run_dir, target)
    return target


def truncate_arrays(run_dir, epoch):
    """Cuts every array file of checkpoint ``epoch`` in half: orbax cannot decode them."""
    for name in glob.glob(os.path.join(str(run_dir), checkpoint.DIRNAME, str(epoch), "state", "**", "d", "*"),
                          recursive=True):
        data = open(name, "rb").read()
        open(name, "wb").write(data[: len(data) // 2])


def epochs_in_csv(run_dir):
    return [float(r["epoch"]) for r in runner.kept_rows(os.path.join(str(run_dir), runner.METRICS_FILE), 10**9)]


def test_a_damaged_newest_checkpoint_names_the_older_one_and_resume_from_older_falls_back(run, tmp_path, capsys):
    copy = copy_of(run[0], tmp_path)
    truncate_arrays(copy, 3)
    capsys.readouterr()
    assert main(["train", "--resume", str(copy)]) == 2
    err = capsys.readouterr().err
    assert "checkpoint 3 in" in err and "cannot be read" in err, err
    assert "the next-older checkpoint, 2, is intact: resume from it with --resume-from-older" in err, err
    assert sorted(os.listdir(copy / checkpoint.DIRNAME)) == ["2", "3"]  # nothing moved without the flag

    assert main(["train", "--resume", str(copy), "--resume-from-older"]) == 0
    out = capsys.readouterr()
    assert "checkpoint 3 is damaged" in out.err and "resuming from checkpoint 2 (--resume-from-older)" in out.err
    assert "resumed" in out.out and "at epoch 2" in out.out
    assert os.listdir(copy / checkpoint.DAMAGED_DIRNAME) == ["3"]
    assert sorted(os.listdir(copy / checkpoint.DIRNAME)) == ["2", "3"]  # epoch 3 trained again and saved
    assert checkpoint.latest_meta(str(copy))["epoch"] == 3
    assert epochs_in_csv(copy) == [0, 1, 2]


def test_without_an_intact_older_checkpoint_the_error_says_so(run, tmp_path, capsys):
    copy = copy_of(run[0], tmp_path)
    truncate_arrays(copy, 3)
    truncate_arrays(copy, 2)
    capsys.readouterr()
    assert main(["train", "--resume", str(copy)]) == 2
    assert "no older checkpoint is intact; start a new run" in capsys.readouterr().err
    assert main(["train", "--resume", str(copy), "--resume-from-older"]) == 2
    assert "no older checkpoint is intact either" in capsys.readouterr().err
    assert main(["train", str(copy / "config.yaml"), "--resume-from-older", "--out", str(tmp_path / "x")]) == 2
    assert "--resume-from-older applies to a resumed run" in capsys.readouterr().err


def read_events(logdir):
    """``[(step, {tag: value})]`` of every scalar event under ``logdir`` as TensorBoard reads
    them: files in name (time) order, TFRecord framing, and a restart marker (a
    ``SessionLog.START`` at step s) dropping the events at s or later read before it."""
    from tensorboardX.proto import event_pb2

    events = []
    for path in sorted(glob.glob(os.path.join(str(logdir), "events.out.tfevents.*"))):
        data, pos = open(path, "rb").read(), 0
        while pos + 12 <= len(data):
            (n,) = struct.unpack("<Q", data[pos:pos + 8])
            if pos + 12 + n + 4 > len(data):
                break  # a record cut short
            event = event_pb2.Event.FromString(data[pos + 12:pos + 12 + n])
            pos += 12 + n + 4
            if event.HasField("session_log") and event.session_log.status == event_pb2.SessionLog.START:
                events = [e for e in events if e[0] < event.step]
            elif event.summary.value:
                events.append((event.step, {v.tag: v.simple_value for v in event.summary.value}))
    return events


def by_step(events):
    """``{step: {tag: value}}`` of :func:`read_events`, failing on a tag logged twice at a step."""
    out: dict = {}
    for step, values in events:
        assert not set(values) & set(out.get(step, {})), (step, values)
        out.setdefault(step, {}).update(values)
    return out


def test_tensorboard_keeps_every_epoch_across_a_kill_after_a_checkpoint(run, tmp_path):
    pytest.importorskip("tensorboardX", reason="TensorBoard events are written only with tensorboardX")
    killed = copy_of(run[1], tmp_path)
    logdir = killed / "tb" / "seed_0"
    metrics = set(runner.kept_rows(os.path.join(str(killed), runner.METRICS_FILE), EPOCHS)[0]) - {"seed", "wall_s"}
    # What the kill left: every metric of both checkpointed epochs (a writer that queues events
    # for a background thread loses the last ones here: their epochs are never run again).
    before = by_step(read_events(logdir))
    assert sorted(before) == [STEPS, 2 * STEPS] and all(set(v) == metrics for v in before.values()), before
    assert main(["train", "--resume", str(killed)]) == 0
    after = by_step(read_events(logdir))
    assert sorted(after) == [STEPS * (e + 1) for e in range(EPOCHS)]  # each epoch once, no gap
    assert all(set(v) == metrics for v in after.values())
    assert {s: after[s] for s in before} == before
    rows = runner.kept_rows(os.path.join(str(killed), runner.METRICS_FILE), EPOCHS)
    assert [after[s]["eval_success"] for s in sorted(after)] == pytest.approx([float(r["eval_success"]) for r in rows])


def test_a_restart_marker_drops_the_events_that_a_resume_runs_again(tmp_path):
    pytest.importorskip("tensorboardX", reason="TensorBoard events are written only with tensorboardX")
    first = runner.EventFile(str(tmp_path))
    for step in (10, 20, 30):  # 30: logged after the last checkpoint, then killed
        first.add_scalars({"x": step / 10}, step)
    again = runner.EventFile(str(tmp_path), purge_step=21)  # resumed after the checkpoint at 20
    again.add_scalars({"x": 3.5}, 30)
    assert len(glob.glob(str(tmp_path / "events.out.tfevents.*"))) == 2
    assert read_events(tmp_path) == [(10, {"x": 1.0}), (20, {"x": 2.0}), (30, {"x": 3.5})]
    first.close()
    again.close()


HEADER = "seed,wall_s,env_steps,epoch,eval_success"


def row(seed, epoch):
    return f"{seed},0.1,{(epoch + 1) * 10},{epoch},0.5"


@pytest.mark.parametrize("content, message", [
    (b"\x00\x9f\xff garbage \x01" * 20, "not UTF-8 text"),
    ("\n".join([HEADER.replace("epoch,", "epoxh,"), row(0, 0), row(0, 1)]).encode(), "no epoch column"),
    ("\n".join(["a,b,c", "1,2,3"]).encode(), "starts with a, b, not seed, wall_s"),
    ("\n".join([HEADER, row(0, 0), "0,0.1,20", row(0, 1)]).encode(), "line 3 has 3 field(s), the header 5"),
    (b"", "empty, but the checkpoint is after epoch 2: 4 row(s)"),
    ("\n".join([HEADER, row(0, 0), row(1, 0)]).encode(), "2 of its 4 row(s) before the checkpoint's epoch 2 are "
                                                          "missing (seed 0: epoch(s) 1; seed 1: epoch(s) 1)"),
    ("\n".join([HEADER, row(0, 0), row(1, 0), row(0, 1), row(1, 1)[:6]]).encode(), "seed 1: epoch(s) 1"),
])
def test_a_damaged_or_cut_metrics_csv_is_named_with_what_is_wrong(tmp_path, content, message):
    path = tmp_path / runner.METRICS_FILE
    path.write_bytes(content)
    with pytest.raises(ValueError) as info:
        runner.RunLog(str(tmp_path), [0, 1], resume_epoch=2, steps_per_epoch=10)
    assert str(path) in str(info.value) and message in str(info.value), str(info.value)
    assert "move it aside to start a new one at epoch 2" in str(info.value)
    assert path.read_bytes() == content  # left as it was


def test_complete_rows_and_a_row_cut_by_a_kill_resume(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "_summary_writer", lambda: None)
    path = tmp_path / runner.METRICS_FILE
    path.write_text("\n".join([HEADER, row(0, 0), row(1, 0), row(0, 1), row(1, 1), row(0, 2)[:5]]))
    runner.RunLog(str(tmp_path), [0, 1], resume_epoch=2, steps_per_epoch=10).close()
    assert epochs_in_csv(tmp_path) == [0, 0, 1, 1]


def test_a_resume_refuses_a_cut_metrics_csv_before_training(run, tmp_path, capsys):
    copy = copy_of(run[0], tmp_path)
    path = copy / runner.METRICS_FILE
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:2]) + "\n")  # the header and epoch 0: epochs 1 and 2 lost
    before = path.read_bytes()
    capsys.readouterr()
    assert main(["train", "--resume", str(copy), "--set", f"train.epochs={EPOCHS + 1}"]) == 2
    out = capsys.readouterr()
    assert f"{path}: 2 of its 3 row(s) before the checkpoint's epoch 3 are missing (seed 0: epoch(s) 1-2)" in out.err
    assert "epoch    3" not in out.out and path.read_bytes() == before
    assert checkpoint.latest_meta(str(copy))["epoch"] == EPOCHS  # nothing trained


@pytest.mark.parametrize("damage, message", [
    (lambda text: b"\x89PNG\r\n\x1a\n\x00\x00" + text.encode()[:40], "not UTF-8 text"),
    (lambda text: text.replace("env:", "env: [", 1).encode(), "is not valid YAML"),
    (lambda text: b"algo: 3\n", "algo: expected a mapping"),
    (lambda text: text.replace("hidden: 16", "hidden: 64").encode(), "differs from the config saved in checkpoint 3"),
    (lambda text: text[: text.index("train:")].encode(), "differs from the config saved in checkpoint 3"),
])
def test_a_damaged_config_yaml_is_one_error_naming_it(run, tmp_path, capsys, damage, message):
    copy = copy_of(run[0], tmp_path)
    path = copy / runner.CONFIG_FILE
    path.write_bytes(damage(path.read_text()))
    capsys.readouterr()
    assert main(["train", "--resume", str(copy)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rpl-jax train: error: ") and str(path) in err and message in err, err


def test_a_damaged_checkpoint_resume_prints_one_line_without_tracebacks(run, tmp_path):
    copy = copy_of(run[0], tmp_path)
    truncate_arrays(copy, 3)
    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    proc = subprocess.run([sys.executable, "-m", "rpl_jax.testing.probe_cli", "train", "--resume", str(copy)],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rpl-jax train: error: checkpoint 3 in"), proc.stderr
    assert "Traceback" not in proc.stderr and "WARNING" not in proc.stderr


def test_closed_loop_callbacks_are_dropped_and_other_unraisable_errors_kept(monkeypatch):
    import asyncio
    import threading

    seen = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: seen.append(str(u.exc_value)))
    checkpoint._quiet_closed_loop_callbacks()
    checkpoint._quiet_closed_loop_callbacks()  # once only
    loop = asyncio.new_event_loop()
    loop.close()

    def late_callback():  # what tensorstore does when a read completes after the loop closed
        try:
            loop.call_soon_threadsafe(lambda: None)
        except RuntimeError as e:
            sys.unraisablehook(type("U", (), {"exc_type": type(e), "exc_value": e, "exc_traceback": e.__traceback__,
                                              "err_msg": None, "object": None})())
        try:
            raise RuntimeError("something else")
        except RuntimeError as e:
            sys.unraisablehook(type("U", (), {"exc_type": type(e), "exc_value": e, "exc_traceback": e.__traceback__,
                                              "err_msg": None, "object": None})())

    t = threading.Thread(target=late_callback)
    t.start()
    t.join()
    assert seen == ["something else"]


def test_library_logging_goes_to_the_run_dir_and_warnings_still_to_stderr(tmp_path, capfd):
    import logging

    absl = logging.getLogger("absl")
    before = (absl.level, absl.propagate, list(absl.handlers))
    with runner.library_log(str(tmp_path)):
        absl.info("Finished saving checkpoint")
        absl.warning("a real warning")
    assert (absl.level, absl.propagate, list(absl.handlers)) == before
    log = (tmp_path / runner.LIBRARY_LOG).read_text()
    assert "Finished saving checkpoint" in log and "a real warning" in log
    err = capfd.readouterr().err
    assert "a real warning" in err and "Finished saving" not in err


N, BAD, STEP = 6, (1, 4), 6  # T = 10: a bad env diverges once per rollout, at its 6th step


def test_huge_finite_physics_or_observations_count_as_diverged():
    from envs.env import DIVERGENCE_BOUND, EnvState, VecEnv, finite_mask
    from rpl_jax.testing.probe_envs import DivergingPoint

    def state(obs, data):
        return EnvState(data=data, obs=obs, reward=jnp.zeros(3), done=jnp.zeros(3), truncated=jnp.zeros(3))

    fine = jnp.zeros((3, 2))
    huge = fine.at[1, 0].set(1e9)
    assert finite_mask(state(huge, fine)).tolist() == [True, True, True]  # no bound: finite is fine
    assert finite_mask(state(huge, fine), DIVERGENCE_BOUND).tolist() == [True, False, True]
    assert finite_mask(state(fine, {"pos": -huge}), DIVERGENCE_BOUND).tolist() == [True, False, True]
    assert finite_mask(state(fine.at[2, 1].set(-1e5), fine), DIVERGENCE_BOUND).tolist() == [True, True, True]

    class Loose(DivergingPoint):
        divergence_bound = 1e10  # a task whose values may be this large

    def diverged(env):  # one step of a VecEnv whose bad envs jump to 1e9 at their first step
        venv = VecEnv(env, N)
        return venv.step(venv.reset(jax.random.key(0)), jnp.zeros((N, 2))).info["diverged"].tolist()

    assert diverged(DivergingPoint(BAD, 1, value=1e9)) == [float(i in BAD) for i in range(N)]
    assert diverged(Loose(BAD, 1, value=1e9)) == [0.0] * N


def test_training_counts_huge_finite_physics_as_nan_resets_and_stores_none_of_it():
    from rpl_jax import config, train
    from rpl_jax.testing import reference
    from rpl_jax.testing.probe_envs import DivergingPoint

    sets = ["algo.hidden=16", "algo.depth=1", "algo.batch_size=32", "algo.target_update=step", f"train.num_envs={N}",
            "train.eval.envs=6", "train.cycles_per_epoch=1", "train.updates_per_cycle=1", "train.buffer_size=400"]
    cfg = config.load(None, sets, check_env=False)
    setup = train.make_setup(cfg, DivergingPoint(BAD, STEP, value=1e9))
    ts = jax.jit(lambda k: train.init_train_state(setup, k, config.hparams(cfg, 2)))(jax.random.key(0))
    ts, metrics = jax.jit(lambda s, k: reference.collect(setup, s, k))(ts, jax.random.key(1))
    assert int(metrics["nan_resets"]) == len(BAD)
    stored = jax.device_get(ts.buffer.data)
    assert all(np.all(np.abs(x) < 1e3) for x in jax.tree_util.tree_leaves(stored) if x.dtype.kind == "f")
    assert all(np.all(np.abs(x) < 1e3) for x in jax.tree_util.tree_leaves(jax.device_get(ts.norm)) if x.dtype.kind == "f")
    np.testing.assert_array_equal(np.asarray(ts.buffer.length)[:N], [STEP - 1 if i in BAD else 10 for i in range(N)])
