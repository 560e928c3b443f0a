"""``rpl-jax train | sweep | eval | plot`` and ``rollout --policy`` on the probe task."""

import argparse
import csv
import io
import os
import re
import struct
import subprocess
import sys
import time

import jax
import numpy as np
import pytest
import yaml

from rpl_jax import config, export, runner
from rpl_jax.commands.main import main
from rpl_jax.testing import probe_cli

TINY = probe_cli.tiny_config()


@pytest.fixture(scope="module", autouse=True)
def probe_tasks():
    probe_cli.register()


@pytest.fixture(scope="module")
def run(tmp_path_factory, probe_tasks):
    tmp = tmp_path_factory.mktemp("cli")
    path = tmp / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY))
    out = tmp / "run"
    assert main(["train", str(path), "--seeds", "2", "--out", str(out)]) == 0
    return out


def test_invalid_config_fails_fast_with_every_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("env: {name: FetchReach}\n"
                   "algo: {actor_lrr: 1.0e-3, gamma: high, batch_size: 512, critic_lr: .nan}\n"
                   "train: {num_envs: 0, buffer_size: 256, checkpoint_every: -1}\n")
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONPATH=os.path.dirname(os.path.dirname(__file__)))
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "rpl_jax", "train", str(bad)], env=env, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    assert proc.returncode == 2
    for part in ("6 config error(s)", "algo.actor_lrr: unknown key (did you mean 'actor_lr'?)", "algo.gamma: expected float",
                 "train.num_envs: must be > 0", "algo.batch_size: 512 is larger than the buffer",
                 "algo.critic_lr: must be finite", "train.checkpoint_every: must be >= 0"):
        assert part in proc.stderr, proc.stderr
    assert elapsed < 2.0, f"validation took {elapsed:.2f} s"


def test_task_option_errors_come_with_the_config_errors(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"env": {"name": "FetchPush", "overrides": {"friction_range": [-0.5, 1.0]}},
                                   "train": {"num_envs": 0}}))
    assert main(["train", str(bad), "--out", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err
    assert "2 config error(s)" in err and "train.num_envs: must be > 0" in err
    assert "env.overrides: invalid task config: friction_range must be >= 0.0" in err
    assert not (tmp_path / "never").exists()


def test_run_directory_layout(run):
    assert config.load(str(run / "config.yaml"), check_env=False).algo.hidden == 16
    with open(run / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["seed"], float(r["epoch"])) for r in rows] == [("0", 0), ("1", 0), ("0", 1), ("1", 1)]
    assert {"nan_resets", "skipped_updates", "eval_success", "env_steps"} <= set(rows[0])
    assert sorted(os.listdir(run / "checkpoints")) == ["1", "2"]
    assert sorted(os.listdir(run / "policy")) == ["seed_0", "seed_1"]
    events = [f for f in os.listdir(run / "tb" / "seed_1") if f.startswith("events.out.tfevents")]
    scalars = read_scalars(run / "tb" / "seed_1" / events[0])
    success = [float(r["eval_success"]) for r in rows if r["seed"] == "1"]
    assert [v for _, v in scalars["eval_success"]] == pytest.approx(success)
    assert [s for s, _ in scalars["eval_success"]] == [80, 160]


def read_scalars(path):
    """``{tag: [(step, value)]}`` from a TensorBoard event file (TFRecord framing)."""
    from tensorboardX.proto import event_pb2

    out = {}
    data = open(path, "rb").read()
    pos = 0
    while pos < len(data):
        (n,) = struct.unpack("<Q", data[pos:pos + 8])
        event = event_pb2.Event.FromString(data[pos + 12:pos + 12 + n])
        pos += 12 + n + 4
        for v in event.summary.value:
            out.setdefault(v.tag, []).append((event.step, v.simple_value))
    return out


def test_exported_policy_acts_like_the_trained_one(run):
    from rpl_jax import checkpoint
    from rpl_jax.train import make_policy, make_train

    cfg = config.load(str(run / "config.yaml"))
    env, policy_fn, cstate0 = export.load_policy(str(run / "policy" / "seed_1"))
    trainer = make_train(cfg, env)
    template = jax.eval_shape(lambda: trainer.init([0, 1]))
    ckpt = checkpoint.Checkpointer(str(run), cfg, [0, 1])
    try:
        ts, epoch = ckpt.restore(template)
    finally:
        ckpt.close()
    assert epoch == 2
    seed1 = jax.tree_util.tree_map(lambda x: x[1], ts)
    obs = trainer.setup.venv.reset(jax.random.key(5)).obs
    want, _, _ = make_policy(trainer.setup, seed1, True)(obs, (), jax.random.key(0))
    got = jax.vmap(lambda o: policy_fn(o, cstate0, jax.random.key(0))[0])(obs)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7)


def test_find_policies_takes_a_run_its_policy_folder_or_one_seed(run):
    seeds = export.find_policies(str(run))
    assert [os.path.basename(p) for p in seeds] == ["seed_0", "seed_1"]
    assert export.find_policies(str(run / "policy")) == seeds
    assert export.find_policies(seeds[1]) == [seeds[1]]


def test_eval_rollout_policy_and_plot(run, capsys):
    assert main(["eval", str(run), "--episodes", "8"]) == 0
    out = capsys.readouterr().out
    assert "seed_0: success" in out and "seed_1: success" in out
    report = yaml.safe_load((run / "eval.json").read_text())
    assert [p["seed"] for p in report["policies"]] == [0, 1] and report["episodes"] == 8
    # Evaluating again keeps the earlier report under the first free eval-k.json.
    first = (run / "eval.json").read_bytes()
    assert main(["eval", str(run), "--episodes", "4", "--seed", "3"]) == 0
    kept = [line.split()[-1] for line in capsys.readouterr().out.splitlines() if line.startswith("kept the earlier")]
    assert len(kept) == 1 and open(kept[0], "rb").read() == first, kept
    assert yaml.safe_load((run / "eval.json").read_text())["seed"] == 3
    assert main(["rollout", "--policy", str(run / "policy" / "seed_0"), "--episodes", "8", "--num-envs", "4",
                 "--json"]) == 0
    summary = yaml.safe_load(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["env"] == "PointGoal" and summary["episodes"] == 8 and 0 <= summary["success_rate"] <= 1
    assert main(["rollout", "--policy", str(run / "policy" / "seed_0"), "--controller", "p"]) == 2
    assert main(["plot", str(run)]) == 0
    assert (run / "plots" / "eval_success.png").stat().st_size > 0
    assert (run / "plots" / "eval_success.svg").read_text().lstrip().startswith("<?xml")
    assert main(["plot", str(run)]) == 0  # the default under plots/ is remade
    assert main(["plot", str(run), "--x", "env_steps", "wall_s", "--out", str(run / "plots" / "both")]) == 0
    assert "wall-clock (s)" in (run / "plots" / "both.svg").read_text()
    capsys.readouterr()
    assert main(["plot", str(run), "--out", str(run / "plots" / "eval_success")]) == 2  # a named --out is not
    assert "the file exists" in capsys.readouterr().err
    assert main(["plot", str(run / "policy")]) == 2


def test_sweep_groups_split_on_static_settings(tmp_path):
    from rpl_jax import sweep

    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump({"base": "tiny.yaml", "grid": {
        "algo.actor_lr": [0.001, 0.01], "algo.hidden": [8, 16], "train.her.k": [2.0, 4.0], "algo.name": ["td3"]}},
        sort_keys=False))
    groups = sweep.load_sweep(str(path)).groups()
    assert [[p.name for p in g] for g in groups] == [
        [f"actor_lr={lr},hidden={h},her.k={k},name=td3" for lr in (0.001, 0.01) for k in (2.0, 4.0)] for h in (8, 16)]


def test_sweep_runs_a_group_in_one_vmapped_call(tmp_path, capsys):
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    sweep_file = tmp_path / "sweep.yaml"
    sweep_file.write_text(yaml.safe_dump({"base": "tiny.yaml", "seeds": 2, "set": {"train.epochs": 1},
                                          "grid": {"algo.actor_lr": [0.001, 0.01]}}))
    out = tmp_path / "sweep"
    assert main(["sweep", str(sweep_file), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "group 1/1: 2 point(s) x 2 seed(s) = 4 runs in one call" in printed
    with open(out / "summary.csv", newline="") as f:
        summary = list(csv.DictReader(f))
    medians = {lr: float(np.median([float(r["eval_success"]) for r in summary if r["run"] == f"actor_lr={lr}"]))
               for lr in ("0.001", "0.01")}
    best = max(medians, key=lambda lr: (medians[lr], lr == "0.001"))  # ties: the first point
    assert f"best point: actor_lr={best}, median final success {medians[best]:.3f} over 2 seed(s)" in printed
    assert [(r["run"], r["seed"]) for r in summary] == [
        (f"actor_lr={lr}", s) for lr in ("0.001", "0.01") for s in ("0", "1")]
    loss = {(r["run"], r["seed"]): float(r["actor_loss"]) for r in summary}
    assert loss[("actor_lr=0.001", "0")] != loss[("actor_lr=0.01", "0")]  # each run has its own coefficients
    run = out / "actor_lr=0.01"
    assert config.load(str(run / "config.yaml"), check_env=False).algo.actor_lr == 0.01
    assert sorted(os.listdir(run / "policy")) == ["seed_0", "seed_1"]
    with open(run / "metrics.csv", newline="") as f:
        assert [(r["seed"], float(r["epoch"])) for r in csv.DictReader(f)] == [("0", 0), ("1", 0)]


def test_an_interrupted_sweep_exports_and_summarises_what_it_ran(tmp_path, monkeypatch):
    import contextlib

    from rpl_jax import export, runner

    class StopAfterOneEpoch:  # what a SIGTERM during the first epoch leaves in run_epochs' stop list
        checks = 0

        def __bool__(self):
            self.checks += 1
            return self.checks > 1

    monkeypatch.setattr(runner, "stop_requests", lambda: contextlib.nullcontext(StopAfterOneEpoch()))
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    sweep_file = tmp_path / "sweep.yaml"
    sweep_file.write_text(yaml.safe_dump({"base": "tiny.yaml", "seeds": 2, "set": {"train.epochs": 5},
                                          "grid": {"algo.actor_lr": [0.001, 0.01]}}))
    out = tmp_path / "sweep"
    assert main(["sweep", str(sweep_file), "--out", str(out)]) == runner.INTERRUPTED
    with open(out / "summary.csv", newline="") as f:
        assert [(r["run"], r["seed"], r["epoch"]) for r in csv.DictReader(f)] == [
            (f"actor_lr={lr}", s, "0.0") for lr in ("0.001", "0.01") for s in ("0", "1")]
    for lr in ("0.001", "0.01"):
        policies = export.find_policies(str(out / f"actor_lr={lr}"))
        assert [export.read_meta(p)["epoch"] for p in policies] == [0, 0]  # the last epoch trained


def test_sweep_errors_are_all_reported(tmp_path, capsys):
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    sweep_file = tmp_path / "sweep.yaml"
    sweep_file.write_text(yaml.safe_dump({"base": "tiny.yaml", "seed": 2,
                                          "grid": {"algo.hiden": [8], "train.num_envs": [0, 4]}}))
    assert main(["sweep", str(sweep_file)]) == 2
    err = capsys.readouterr().err
    assert "seed: unknown sweep key (did you mean 'seeds'?)" in err
    assert "algo.hiden: unknown key (did you mean 'hidden'?)" in err and "train.num_envs: must be > 0" in err


def test_sweep_reports_a_one_line_config_error(tmp_path, capsys):
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(dict(TINY, accelerator=5)))
    sweep_file = tmp_path / "sweep.yaml"
    sweep_file.write_text(yaml.safe_dump({"base": "tiny.yaml", "grid": {"algo.actor_lr": [0.001]}}))
    assert main(["sweep", str(sweep_file), "--out", str(tmp_path / "out")]) == 2
    assert "actor_lr=0.001: accelerator: expected a mapping" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_sweep_checks_every_group_against_its_task_before_training(tmp_path, capsys):
    """The second group's buffer is too small for its envs (a make_setup check): reported at
    once, before the first group compiles, and nothing is written."""
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    sweep_file = tmp_path / "sweep.yaml"
    sweep_file.write_text(yaml.safe_dump({"base": "tiny.yaml", "grid": {"train.buffer_size": [100000, 32]}}))
    assert main(["sweep", str(sweep_file), "--out", str(tmp_path / "out")]) == 2
    captured = capsys.readouterr()
    assert "buffer_size=32: train.buffer_size=32 holds" in captured.err and "group 1/" not in captured.out
    assert not (tmp_path / "out").exists()


def test_seeds_beyond_int32_are_refused_before_anything_is_written(tmp_path, capsys):
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    out = tmp_path / "run"
    assert main(["train", str(tmp_path / "tiny.yaml"), "--set", "train.seed=2147483647", "--seeds", "2",
                 "--out", str(out)]) == 2
    assert "train.seed=2147483647 with 2 seeds (up to 2147483648): seeds must lie in" in capsys.readouterr().err
    assert not out.exists()


def test_a_run_dir_without_a_committed_checkpoint_is_neither_resumed_nor_overwritten(tmp_path, capsys):
    """What a run that failed before its first checkpoint leaves (an empty checkpoints/): --resume
    says there is nothing to resume, --out refuses it and says why; nothing in it is touched."""
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    assert main(["train", "--resume", str(run)]) == 2
    assert "no committed checkpoint" in capsys.readouterr().err
    assert main(["train", str(tmp_path / "tiny.yaml"), "--out", str(run)]) == 2
    assert "it holds no committed checkpoint" in capsys.readouterr().err
    assert sorted(p.name for p in run.iterdir()) == ["checkpoints"] and not any((run / "checkpoints").iterdir())


def test_progress_bar_redraws_one_line():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    stream = Tty()
    bar = runner.Progress(10, stream=stream)
    bar.update(5, 4000, 1234.0, 0.5)
    text = stream.getvalue()
    assert text.startswith("\r[") and "epoch 5/10" in text and "1,234 steps/s" in text and "success 0.500" in text
    assert "\n" not in text
    quiet = io.StringIO()
    runner.Progress(10, stream=quiet).update(5, 4000, 1.0, 0.5)
    assert quiet.getvalue() == ""


def test_eval_compiles_once_per_run_and_matches_each_seed_alone(run, capsys, monkeypatch):
    # `rpl-jax eval` passes each seed's parameters to ONE compiled episode program; each
    # seed's figures must equal that seed evaluated on its own (a program with its parameters
    # baked in), so no seed is evaluated with another's parameters.
    from envs.env import VecEnv
    from rpl_jax import rollout

    made = []
    real = rollout.make_episode_fn
    monkeypatch.setattr(rollout, "make_episode_fn", lambda *a, **k: made.append(k) or real(*a, **k))
    assert main(["eval", str(run), "--episodes", "8", "--num-envs", "4"]) == 0
    capsys.readouterr()
    assert made == [{"takes_params": True}], made
    report = yaml.safe_load((run / "eval.json").read_text())
    for entry in report["policies"]:
        env, policy_fn, cstate0 = export.load_policy(entry["policy"])
        alone = real(VecEnv(env, 4), policy_fn, cstate0)
        stats = [alone(jax.random.fold_in(jax.random.key(0), i)) for i in range(2)]
        ret = float(np.mean(np.concatenate([np.asarray(s["return"]) for s in stats])))
        assert entry["return"] == pytest.approx(ret, rel=1e-6, abs=1e-6), (entry, ret)


def test_epoch_line_warns_when_a_run_skipped_every_update(capsys):
    from rpl_jax.runner import epoch_line

    line = epoch_line(100, updates_per_epoch=40)
    line(3, {"eval_success": np.array([0.5, 0.6]), "skipped_updates": np.array([0.0, 12.0])}, 10.0)
    out = capsys.readouterr()
    assert "epoch    3" in out.out and out.err == ""  # some skipped updates: no warning
    line(4, {"eval_success": np.array([0.5, 0.6]), "skipped_updates": np.array([40.0, 3.0])}, 10.0)
    err = capsys.readouterr().err
    assert "warning: epoch 4: run(s) [0] skipped all 40 updates" in err, err


def _snapshot(path):
    """``{relative path: bytes}`` of every file under ``path``."""
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def test_bad_outputs_are_refused_before_any_work_and_nothing_written_is_lost(run, tmp_path, capsys):
    import shutil

    cfg_file = tmp_path / "tiny.yaml"
    cfg_file.write_text(yaml.safe_dump(TINY))
    # A finished run without checkpoints (a sweep point, checkpoint_every 0): refused, kept byte for byte.
    done = tmp_path / "done"
    shutil.copytree(run, done, ignore=shutil.ignore_patterns("checkpoints"))
    before = _snapshot(done)
    assert main(["train", str(cfg_file), "--out", str(done)]) == 2
    assert "exists and is not empty" in capsys.readouterr().err
    assert _snapshot(done) == before
    # With checkpoints the message says how to continue it.
    assert main(["train", str(cfg_file), "--out", str(run)]) == 2
    assert f"--resume {run}" in capsys.readouterr().err
    # A file, or a path under a file.
    (tmp_path / "afile").write_text("keep")
    assert main(["train", str(cfg_file), "--out", str(tmp_path / "afile")]) == 2
    assert "exists and is not a directory" in capsys.readouterr().err
    assert main(["plot", str(run), "--out", str(tmp_path / "afile" / "x")]) == 2
    assert "is not a directory" in capsys.readouterr().err
    assert (tmp_path / "afile").read_text() == "keep"
    # A sweep into a directory that holds results, and grid values that name one point twice.
    sweep_file = tmp_path / "sweep.yaml"
    sweep_file.write_text(yaml.safe_dump({"base": "tiny.yaml", "grid": {"algo.actor_lr": [0.001]}}))
    assert main(["sweep", str(sweep_file), "--out", str(done)]) == 2
    assert "exists and is not empty" in capsys.readouterr().err
    assert _snapshot(done) == before
    sweep_file.write_text("base: tiny.yaml\ngrid: {algo.actor_lr: [0.001, 1.0e-3]}\n")
    assert main(["sweep", str(sweep_file), "--out", str(tmp_path / "never")]) == 2
    assert "2 points are named 'actor_lr=0.001'" in capsys.readouterr().err
    assert not (tmp_path / "never").exists()


def test_resume_refuses_fewer_epochs_than_done_and_keeps_the_run(run, tmp_path, capsys):
    import shutil

    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    before = _snapshot(copy)
    assert main(["train", "--resume", str(copy), "--set", "train.epochs=1"]) == 2
    assert "has already trained 2 epochs" in capsys.readouterr().err
    assert _snapshot(copy) == before


def test_resume_of_a_run_another_process_is_training_is_refused_before_compiling(run, tmp_path, capsys, monkeypatch):
    import shutil

    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    before = _snapshot(copy)
    monkeypatch.setattr("rpl_jax.train.make_train", _never_called)
    with runner.claim_run_dir(str(copy)):
        assert main(["train", "--resume", str(copy), "--set", "train.epochs=3"]) == 2
        assert f"pid {os.getpid()}) is training in this directory" in capsys.readouterr().err
    assert _snapshot(copy) == before


def _never_called(*args, **kwargs):
    raise AssertionError("compiled although the run directory was taken")


def test_unreadable_policy_is_named_before_any_seed_is_evaluated(run, tmp_path, capsys):
    import shutil

    copy = tmp_path / "run"
    shutil.copytree(run, copy, ignore=shutil.ignore_patterns("checkpoints", "tb"))
    (copy / "policy" / "seed_1" / "params.npz").write_bytes(b"not a zip file")
    before = _snapshot(copy)  # an earlier eval.json included
    assert main(["eval", str(copy), "--episodes", "4"]) == 2
    out, err = capsys.readouterr()
    assert f"{copy / 'policy' / 'seed_1' / 'params.npz'}: its bytes differ from the sha256" in err
    assert "seed_0: success" not in out and _snapshot(copy) == before
    # One bit of a weight, in a file numpy still reads: refused too, by rollout as by eval.
    params = copy / "policy" / "seed_0" / "params.npz"
    shutil.copy(run / "policy" / "seed_0" / "params.npz", params)
    data = bytearray(params.read_bytes())
    data[len(data) // 2] ^= 0x01
    params.write_bytes(bytes(data))
    assert main(["rollout", "--policy", str(params.parent), "--episodes", "4", "--num-envs", "4"]) == 2
    assert f"{params}: its bytes differ from the sha256" in capsys.readouterr().err


def test_argument_mistakes_get_one_clear_error(run, tmp_path, capsys):
    from rpl_jax.commands.args import positive_float_arg

    cfg_file = tmp_path / "tiny.yaml"
    cfg_file.write_text(yaml.safe_dump(TINY))
    with pytest.raises(SystemExit) as e:  # argparse's exit
        main(["rollout", "--env", "PointGoal", "--set", "gain=[0.5,"])
    assert e.value.code == 2 and "--set gain: '[0.5,' is not valid YAML" in capsys.readouterr().err
    assert main(["train", str(cfg_file), "--set", "algo.hidden=[64,", "--out", str(tmp_path / "x")]) == 2
    assert "--set algo.hidden: '[64,' is not valid YAML" in capsys.readouterr().err
    assert main(["train", str(cfg_file), "--process-id", "1", "--out", str(tmp_path / "x")]) == 2
    assert "--process-id only apply to a multi-host run: add --distributed" in capsys.readouterr().err
    (tmp_path / "empty.yaml").write_text("")
    assert main(["train", str(tmp_path / "empty.yaml"), "--out", str(tmp_path / "x")]) == 2
    assert "the config file is empty" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    for bad in ("inf", "nan", "0", "-1"):
        with pytest.raises(argparse.ArgumentTypeError, match="finite number > 0"):
            positive_float_arg(bad)
    # rollout --policy takes a run directory, as eval and render do: the seed whose last
    # evaluation was best, named on stderr.
    assert main(["rollout", "--policy", str(run), "--episodes", "4", "--num-envs", "4", "--json"]) == 0
    out = capsys.readouterr()
    used = re.search(r"holds 2 policies; using (seed_\d+)", out.err).group(1)
    assert str(run / "policy" / used) in out.out


def test_a_policy_file_cut_short_is_one_clear_error_for_eval_and_rollout(run, tmp_path, capsys):
    import shutil

    copy = tmp_path / "policy"
    shutil.copytree(run / "policy" / "seed_0", copy)
    text = (copy / "policy.yaml").read_text()
    (copy / "policy.yaml").write_text(text[: text.index("  train:")])  # the tail, with the train section, lost
    for argv in (["eval", str(copy), "--episodes", "4"], ["rollout", "--policy", str(copy), "--episodes", "4"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert f"{copy / 'policy.yaml'}: lacks config.train.num_envs, config.train.eval.envs (cut short" in err, err


def test_the_best_point_reads_the_kept_success_and_skips_unevaluated_runs():
    from rpl_jax.sweep import best_point

    rows = [{"run": "a", "seed": 0, "eval_success": 0.9, "kept_eval_success": 0.5},
            {"run": "a", "seed": 1, "eval_success": 0.9, "kept_eval_success": 0.7},
            {"run": "b", "seed": 0, "eval_success": 0.1, "kept_eval_success": 0.8},
            {"run": "c", "seed": 0, "eval_success": float("nan")}]
    assert best_point(rows).startswith("best point: b, median final success 0.800 over 1 seed(s) (next: a 0.600)")
    assert best_point([{"run": "c", "seed": 0, "eval_success": float("nan")}]) is None
