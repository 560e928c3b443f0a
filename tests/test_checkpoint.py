"""Checkpoints: a run killed mid-way and resumed equals the uninterrupted run bit for bit."""

import csv
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from rpl_jax import checkpoint, config
from rpl_jax.testing import probe_cli

HERE = os.path.dirname(os.path.abspath(__file__))
TINY = probe_cli.tiny_config(epochs=10)


def launch(tmp, *args):
    """``rpl-jax`` in a subprocess with the probe tasks; compilations shared through the CLI's
    own persistent cache (``RPL_JAX_XLA_CACHE``, see :mod:`rpl_jax.xla_cache`)."""
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    env.update(JAX_PLATFORMS="cpu", PYTHONPATH=os.path.dirname(HERE), RPL_JAX_XLA_CACHE=str(tmp / "jax-cache"),
               JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0", JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="0")
    return subprocess.Popen([sys.executable, "-m", "rpl_jax.testing.probe_cli", *map(str, args)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def finish(proc, timeout=240):
    out, _ = proc.communicate(timeout=timeout)
    return proc.returncode, out


def rows(run_dir):
    """metrics.csv rows without the wall-clock column."""
    with open(run_dir / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def flat_leaves(nested, prefix=""):
    out = {}
    for k, v in nested.items():
        if isinstance(v, dict):
            out.update(flat_leaves(v, f"{prefix}{k}/"))
        else:
            out[prefix + k] = np.asarray(v)
    return out


def wait_for_checkpoint(run_dir, proc, timeout=240):
    start = time.time()
    ckpt = run_dir / "checkpoints"
    while time.time() - start < timeout:
        if ckpt.is_dir() and any(d.isdigit() for d in os.listdir(ckpt)):  # renamed, i.e. committed
            return
        assert proc.poll() is None, proc.communicate()[0]
        time.sleep(0.01)
    raise AssertionError("no checkpoint appeared")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """An uninterrupted run, and one SIGKILLed after its first checkpoint then resumed."""
    tmp = tmp_path_factory.mktemp("ckpt")
    cfg_path = tmp / "tiny.yaml"
    cfg_path.write_text(yaml.safe_dump(TINY))
    full, killed = tmp / "full", tmp / "killed"
    rc, out = finish(launch(tmp, "train", cfg_path, "--seeds", 2, "--out", full))
    assert rc == 0, out
    # The CLI turned its persistent cache on by itself (no JAX_COMPILATION_CACHE_DIR given).
    assert (tmp / "jax-cache").is_dir() and os.listdir(tmp / "jax-cache"), "rpl-jax train wrote no XLA cache"
    proc = launch(tmp, "train", cfg_path, "--seeds", 2, "--out", killed)
    wait_for_checkpoint(killed, proc)
    proc.send_signal(signal.SIGKILL)
    rc_kill, _ = finish(proc)
    epochs_before = len(rows(killed)) // 2
    rc, resume_out = finish(launch(tmp, "train", "--resume", killed))
    return {"tmp": tmp, "cfg": cfg_path, "full": full, "killed": killed, "rc_kill": rc_kill,
            "epochs_before": epochs_before, "rc_resume": rc, "resume_out": resume_out}


def test_killed_then_resumed_run_equals_uninterrupted_bit_for_bit(runs):
    assert runs["rc_kill"] == -signal.SIGKILL
    assert runs["epochs_before"] < TINY["train"]["epochs"]  # killed mid-run, not after it
    assert runs["rc_resume"] == 0, runs["resume_out"]
    assert "resumed" in runs["resume_out"]
    full, resumed = rows(runs["full"]), rows(runs["killed"])
    assert len(full) == 2 * TINY["train"]["epochs"]
    assert resumed == full  # every metric of every seed and epoch, as exact decimal floats
    state_full, meta_full = checkpoint.read_state(runs["full"])
    state_resumed, meta_resumed = checkpoint.read_state(runs["killed"])
    assert meta_full["epoch"] == meta_resumed["epoch"] == TINY["train"]["epochs"]
    a, b = flat_leaves(state_full), flat_leaves(state_resumed)
    assert a.keys() == b.keys()
    for k in a:  # parameters, targets, optimiser states, buffer, normaliser, keys, counters
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    for name in ("algo/actor/params", "algo/target_critic/params", "algo/critic_opt", "buffer/data/obs",
                 "buffer/length", "buffer/pos", "norm/goal/m2", "gate/actor_on", "key", "hp/actor_lr", "epoch"):
        assert any(k.startswith(name) for k in a), name
    pa = np.load(runs["full"] / "policy" / "seed_1" / "params.npz")
    pb = np.load(runs["killed"] / "policy" / "seed_1" / "params.npz")
    assert pa.files == pb.files and all(np.array_equal(pa[k], pb[k]) for k in pa.files)


def test_uncommitted_checkpoint_is_never_trusted(runs, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(runs["full"], run)
    last = checkpoint.latest_meta(run)["epoch"]
    # A complete-looking step that was never renamed into place (a save killed before commit).
    shutil.copytree(run / "checkpoints" / str(last), run / "checkpoints" / f"{last + 5}.orbax-checkpoint-tmp-123")
    assert checkpoint.latest_meta(run)["epoch"] == last
    cfg = config.load(str(runs["cfg"]), check_env=False)
    ckpt = checkpoint.Checkpointer(str(run), cfg, [0, 1])
    try:
        assert ckpt.latest_epoch() == last
    finally:
        ckpt.close()


def test_a_joint_training_checkpoint_with_raw_unit_controller_steps_is_refused(runs):
    # Older checkpoints' controller Adam moments are in raw units; resuming would mis-scale them.
    import dataclasses

    cfg = config.load(str(runs["cfg"]), check_env=False)  # the probe has no controller: set the flag alone
    cfg = dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo, train_controller=True))
    ckpt = checkpoint.Checkpointer(str(runs["full"]), cfg, [0, 1])
    try:
        meta = ckpt.read_meta(ckpt.latest_epoch())
        old = {k: v for k, v in meta.items() if k != "controller_steps"}
        for m, refused in ((old, True), (meta, False)):
            with pytest.raises(ValueError) as e:  # train_controller differs from the run's anyway
                ckpt.check(m)
            assert ("controller optimiser stepped in raw parameter units" in str(e.value)) == refused, str(e.value)
    finally:
        ckpt.close()


def test_resume_with_incompatible_config_names_the_differences(runs, tmp_path, capsys):
    from rpl_jax.commands.main import main

    probe_cli.register()
    run = tmp_path / "run"
    shutil.copytree(runs["full"], run)
    rc = main(["train", "--resume", str(run), "--set", "algo.hidden=32", "--set", "algo.actor_lr=0.01",
               "--set", "train.epochs=12"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "algo.hidden: 16 in the checkpoint, 32 now (static)" in err, err
    assert "algo.actor_lr: 0.001 in the checkpoint, 0.01 now" in err
    assert "static config hash differs" in err and "epochs" not in err  # a longer run is allowed
    rc = main(["train", "--resume", str(run), "--seeds", "3"])
    assert rc == 2 and "seeds: [0, 1] in the checkpoint, [0, 1, 2] now" in capsys.readouterr().err
    rc = main(["train", str(runs["cfg"]), "--out", str(run)])
    err = capsys.readouterr().err
    assert rc == 2 and "exists and is not empty" in err and f"continue its training with --resume {run}" in err


def test_sigterm_writes_a_final_checkpoint(runs):
    tmp = runs["tmp"]
    run = tmp / "term"
    proc = launch(tmp, "train", runs["cfg"], "--out", run, "--set", "train.checkpoint_every=1000",
                  "--set", "train.epochs=400")
    start = time.time()
    while not (run / "metrics.csv").exists() or len(rows(run)) < 1:
        assert proc.poll() is None and time.time() - start < 240
        time.sleep(0.01)
    proc.send_signal(signal.SIGTERM)
    rc, out = finish(proc)
    assert rc == 128 + signal.SIGTERM, out
    assert "continue with: rpl-jax train --resume" in out
    meta = checkpoint.latest_meta(run)
    assert 1 <= meta["epoch"] < 400 and meta["epoch"] == len(rows(run))
    # The stopped run's policies are exported, stamped with the last epoch they trained.
    from rpl_jax.export import find_policies, read_meta

    policies = find_policies(str(run))
    assert len(policies) == 1 and read_meta(policies[0])["epoch"] == meta["epoch"] - 1, (policies, out)


def test_a_checkpoint_from_before_an_option_existed_resumes_with_its_default(runs, tmp_path, capsys):
    # As a checkpoint written before train.warmup_steps existed, by a version that still had the
    # switches algo.noise_spread, algo.observe_base and algo.effective_residual (left off) and the
    # evaluation's keys at their old places (config.MOVED): no hp/warmup_steps leaf but an
    # hp/noise_spread one, the switches and the old keys in its config, and a static hash that
    # covered them.
    import orbax.checkpoint as ocp

    from rpl_jax.commands.main import main

    probe_cli.register()
    run = tmp_path / "old"
    shutil.copytree(runs["full"], run, ignore=shutil.ignore_patterns("checkpoints"))
    written = yaml.safe_load((run / "config.yaml").read_text())  # the run's own config.yaml too
    _flatten_moved(written)
    (run / "config.yaml").write_text(yaml.safe_dump(written))
    state, meta = checkpoint.read_state(runs["full"])
    del state["hp"]["warmup_steps"]
    state["hp"]["noise_spread"] = np.zeros_like(state["hp"]["gamma"])
    del meta["config"]["train"]["warmup_steps"]
    meta["config"]["algo"].update(noise_spread=0.0, observe_base=False, effective_residual=False)
    _flatten_moved(meta["config"])
    meta = dict(meta, static_hash="0123456789abcdef")
    del meta["digests"]  # nor the arrays' digests, recorded since
    cfg = config.load(str(runs["cfg"]), check_env=False)
    old = checkpoint.Checkpointer(str(run), cfg, [0, 1])
    old.manager.save(meta["epoch"], args=ocp.args.Composite(state=ocp.args.StandardSave(state),
                                                            meta=ocp.args.JsonSave(meta)), force=True)
    old.close()
    with pytest.warns(UserWarning, match=r"predates the coefficient\(s\) hp/warmup_steps: resuming with this "
                                         r"run's values \(warmup_steps=0\)"):
        rc = main(["train", "--resume", str(run), "--set", "train.epochs=11"])
    assert rc == 0, capsys.readouterr().err
    resumed, _ = checkpoint.read_state(run)
    np.testing.assert_array_equal(resumed["hp"]["warmup_steps"], [0.0, 0.0])
    assert "noise_spread" not in resumed["hp"]
    # A coefficient that a newer run sets is still a difference: the saved config reads as 0.
    rc = main(["train", "--resume", str(run), "--set", "train.epochs=12", "--set", "train.warmup_steps=100"])
    assert rc == 2 and "train.warmup_steps: 0 in the checkpoint, 100 now" in capsys.readouterr().err


def _flatten_moved(raw: dict) -> None:
    """The resolved config ``raw`` with every moved key (config.MOVED: ``train.eval.*``,
    ``train.her.*``, ``algo.sac.*``, ``algo.td3.*``) back at the key it moved from, its section gone."""
    for old, new in config.MOVED.items():
        section, sub, name = new.split(".")
        raw[section][old.split(".")[1]] = raw[section][sub].pop(name)
    for section, sub in {tuple(new.split(".")[:2]) for new in config.MOVED.values()}:
        assert raw[section].pop(sub) == {}


def test_a_checkpoint_with_moved_keys_at_their_old_places_resumes(runs, tmp_path):
    _, meta = checkpoint.read_state(runs["full"])
    _flatten_moved(meta["config"])
    assert "eval" not in meta["config"]["train"] and meta["config"]["train"]["num_eval_envs"] == 4
    assert "her" not in meta["config"]["train"] and meta["config"]["train"]["her_strategy"] == "future"
    assert "td3" not in meta["config"]["algo"] and meta["config"]["algo"]["policy_delay"] == 2
    cfg = config.load(str(runs["cfg"]), check_env=False)
    ckpt = checkpoint.Checkpointer(str(tmp_path / "run"), cfg, [0, 1])
    try:
        ckpt.check(meta)  # no difference
        assert checkpoint.config_differences(meta["config"], cfg) == []
        assert checkpoint.config_differences(meta["config"], config.with_value(cfg, "train.eval.envs", 8)) == [
            "train.eval.envs: 4 in the checkpoint, 8 now (static)"]
    finally:
        ckpt.close()


@pytest.mark.parametrize("key, value", [("noise_spread", 1.0), ("observe_base", True), ("effective_residual", True)])
def test_a_checkpoint_of_a_run_with_a_removed_switch_on_is_refused(runs, tmp_path, key, value):
    _, meta = checkpoint.read_state(runs["full"])
    meta["config"]["algo"][key] = value
    ckpt = checkpoint.Checkpointer(str(tmp_path / "run"), config.load(str(runs["cfg"]), check_env=False), [0, 1])
    try:
        with pytest.raises(ValueError, match=rf"its run trained with algo.{key}: {value!r}, which this version "
                                             "removed .*start a new run"):
            ckpt.check(meta)
    finally:
        ckpt.close()
