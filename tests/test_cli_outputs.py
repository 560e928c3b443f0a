"""Bad outputs and damaged inputs of the CLI get one clear error before any work, and lose
nothing already written: output files, run directories, checkpoints, exported policies."""

import os

import pytest
import yaml

from rpl_jax import export, runner
from rpl_jax.checkpoint import DIRNAME, NoCheckpoint, latest_meta
from rpl_jax.commands.main import main
from rpl_jax.commands.train import keep_aside
from rpl_jax.paths import check_out_file
from rpl_jax.testing import probe_cli


def test_check_out_file_refuses_what_it_cannot_or_should_not_write(tmp_path):
    check_out_file(str(tmp_path / "new" / "deeper" / "f.png"))  # missing parents are made later
    (tmp_path / "old.png").write_text("keep")
    with pytest.raises(ValueError, match="the file exists"):
        check_out_file(str(tmp_path / "old.png"))
    check_out_file(str(tmp_path / "old.png"), replace=True)
    with pytest.raises(ValueError, match="is a directory"):
        check_out_file(str(tmp_path))
    with pytest.raises(ValueError, match="is not a directory"):
        check_out_file(str(tmp_path / "old.png" / "x.png"))
    with pytest.raises(ValueError, match="the path is empty"):
        check_out_file("")
    assert (tmp_path / "old.png").read_text() == "keep"
    assert not (tmp_path / "new").exists()
    assert [p for p in os.listdir(tmp_path) if p.startswith(".rpl-jax-probe")] == []  # the probe is removed


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs /proc")
def test_check_out_file_probes_writing(tmp_path):
    # /proc/self is a directory that even root cannot create files in: only a write finds that.
    with pytest.raises(ValueError, match="cannot write in /proc/self"):
        check_out_file("/proc/self/plot.png")


def test_tune_refuses_an_existing_out_file_before_building_the_task(tmp_path, capsys):
    out = tmp_path / "params.yaml"
    out.write_text("push_gain: 1.0\n")
    assert main(["tune", "--env", "FetchPush", "--controller", "imperfect", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"--out {out}: the file exists" in err and err.count("\n") == 1, err
    assert out.read_text() == "push_gain: 1.0\n"


@pytest.mark.parametrize("command", [["rollout", "--env", "FetchReach"], ["eval", "."],
                                     ["tune", "--env", "FetchPush", "--controller", "imperfect"]])
def test_seed_beyond_int32_is_one_error(command, capsys):
    assert main(command + ["--seed", str(2**32)]) == 2
    err = capsys.readouterr().err
    assert f"--seed={2**32}: seeds must lie in" in err and "Traceback" not in err, err


def test_read_meta_names_what_an_exported_policy_lacks(tmp_path):
    folder = tmp_path / "seed_0"
    folder.mkdir()
    (folder / export.POLICY_FILE).write_text(yaml.safe_dump({"format": export.FORMAT, "env": "FetchPush"}))
    with pytest.raises(ValueError, match="lacks controller, seed, config"):
        export.read_meta(str(folder))
    (folder / export.POLICY_FILE).write_text(yaml.safe_dump({"format": "other/1", "env": "FetchPush"}))
    with pytest.raises(ValueError, match="has format 'other/1'"):
        export.read_meta(str(folder))
    (folder / export.POLICY_FILE).write_text(yaml.safe_dump(
        {"format": export.FORMAT, "env": "FetchPush", "controller": None, "seed": 0, "config": "edited"}))
    with pytest.raises(ValueError, match=r"lacks config \(a mapping\)"):
        export.read_meta(str(folder))


def test_keep_aside_takes_the_first_free_name(tmp_path):
    path = tmp_path / "eval.json"
    assert keep_aside(str(path)) is None
    path.write_text("1")
    (tmp_path / "eval-1.json").write_text("older")
    assert keep_aside(str(path)) == str(tmp_path / "eval-2.json")
    assert not path.exists() and (tmp_path / "eval-2.json").read_text() == "1"
    assert (tmp_path / "eval-1.json").read_text() == "older"


def test_claim_run_dir_removes_only_a_directory_it_made_that_stayed_empty(tmp_path):
    made = tmp_path / "made"
    with runner.claim_run_dir(str(made)):
        assert (made / runner.LOCK_FILE).exists()
    assert not made.exists()  # a config error found after the claim leaves nothing behind
    with runner.claim_run_dir(str(made)):
        (made / "metrics.csv").write_text("epoch\n0\n")
    assert os.listdir(made) == ["metrics.csv"]
    given = tmp_path / "given"
    given.mkdir()
    with runner.claim_run_dir(str(given)):
        pass
    assert given.is_dir() and os.listdir(given) == []  # the user's empty directory stays


def _meta_checkpoint(run_dir, meta):
    """A committed checkpoint holding only the metadata item, as :class:`Checkpointer` writes it."""
    import orbax.checkpoint as ocp

    manager = ocp.CheckpointManager(os.path.abspath(os.path.join(run_dir, DIRNAME)))
    manager.save(3, args=ocp.args.Composite(meta=ocp.args.JsonSave(meta)), force=True)
    manager.wait_until_finished()
    manager.close()


def test_latest_meta_tells_no_checkpoint_from_a_damaged_one(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    with pytest.raises(NoCheckpoint, match="no checkpoints/ directory"):
        latest_meta(str(run_dir))
    (run_dir / DIRNAME).mkdir()
    with pytest.raises(NoCheckpoint, match="no committed checkpoint"):
        latest_meta(str(run_dir))
    _meta_checkpoint(run_dir, {"epoch": 3, "seeds": [0]})
    assert latest_meta(str(run_dir))["epoch"] == 3
    files = [os.path.join(d, f) for d, _, fs in os.walk(run_dir / DIRNAME / "3" / "meta") for f in fs]
    assert files, os.listdir(run_dir / DIRNAME / "3")
    for f in files:
        with open(f, "w") as fh:
            fh.write('{"epoch": 3, "se')  # cut short
    with pytest.raises(ValueError, match=r"checkpoint 3 in .* cannot be read .*; it is the only checkpoint") as e:
        latest_meta(str(run_dir))
    assert not isinstance(e.value, NoCheckpoint)


def test_train_resume_of_a_damaged_checkpoint_names_it(tmp_path, capsys):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    _meta_checkpoint(run_dir, ["not", "a", "mapping"])
    assert main(["train", "--resume", str(run_dir)]) == 2
    err = capsys.readouterr().err
    assert "checkpoint 3" in err and "cannot be read" in err and "Traceback" not in err, err


def test_distributed_run_checks_its_config_and_coordinator_before_joining(tmp_path, capsys):
    probe_cli.register()
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(probe_cli.tiny_config()))
    join = ["--distributed", "--num-processes", "2", "--process-id", "0"]
    assert main(["train", str(cfg), *join, "--coordinator", "localhost:1", "--set", "train.num_envs=-1"]) == 2
    assert "train.num_envs: must be > 0" in capsys.readouterr().err
    assert main(["train", str(cfg), *join, "--coordinator", "host.invalid:1234"]) == 2
    assert "--coordinator host.invalid:1234: cannot resolve host.invalid" in capsys.readouterr().err
    assert main(["train", str(cfg), *join, "--coordinator", "nohostport"]) == 2
    assert "expected HOST:PORT" in capsys.readouterr().err
    accel = tmp_path / "accel.yaml"  # the accelerator: block's variant is checked too
    accel.write_text(yaml.safe_dump({**probe_cli.tiny_config(), "accelerator": {"train.num_envs": -1}}))
    assert main(["train", str(accel), *join, "--coordinator", "localhost:1"]) == 2
    assert "train.num_envs: must be > 0" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["accel.yaml", "tiny.yaml"]  # no run directory was made


def test_out_of_device_memory_is_one_line_naming_the_sizes(monkeypatch, capsys):
    import jax

    from rpl_jax.commands import main as cli

    def exhausted(args):
        raise jax.errors.JaxRuntimeError("RESOURCE_EXHAUSTED: Out of memory while trying to allocate 123 bytes.\nmore")

    args = cli.build_parser().parse_args(["rollout", "--env", "FetchReach"])
    args.func = exhausted  # the command, as if its rollout ran out of device memory
    parser = cli.build_parser()
    monkeypatch.setattr(parser, "parse_args", lambda argv: args)
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    assert cli.main([]) == 1
    err = capsys.readouterr().err
    assert err == ("rpl-jax rollout: error: out of memory (RESOURCE_EXHAUSTED: Out of memory while trying to "
                   "allocate 123 bytes.); lower --num-envs (or --episodes)\n"), err
    assert "train.num_envs" in cli.out_of_memory("train", RuntimeError("RESOURCE_EXHAUSTED: x"))

    def cpu_exhausted(args):  # XLA:CPU's wording
        raise jax.errors.JaxRuntimeError("INTERNAL: Failed to allocate: Out of memory allocating 4000000000 bytes.")

    args.func = cpu_exhausted
    assert cli.main([]) == 1
    assert capsys.readouterr().err == ("rpl-jax rollout: error: out of memory (INTERNAL: Failed to allocate: Out of "
                                       "memory allocating 4000000000 bytes.); lower --num-envs (or --episodes)\n")

    def host(args):
        raise MemoryError()

    args.func = host
    assert cli.main([]) == 1
    assert capsys.readouterr().err == "rpl-jax rollout: error: out of memory (MemoryError); lower --num-envs (or --episodes)\n"

    def other(args):
        raise RuntimeError("something else")

    args.func = other
    with pytest.raises(RuntimeError, match="something else"):  # not swallowed
        cli.main([])


def test_argument_mistakes_are_one_line_and_the_version_is_printed(capsys, tmp_path):
    from rpl_jax import __version__
    from rpl_jax.commands.main import main

    with pytest.raises(SystemExit) as e:
        main(["train", "configs/fetch_reach/ddpg.yaml", "--seeds", "0"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.count("\n") == 1 and "usage:" not in err
    assert err == "rpl-jax train: error: argument --seeds: must be a positive integer (> 0), got 0 (see rpl-jax train --help)\n"
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out == f"rpl-jax {__version__}\n"
    assert main(["eval", str(tmp_path / "nowhere")]) == 2
    assert capsys.readouterr().err == f"rpl-jax eval: error: {tmp_path / 'nowhere'}: no such file or directory\n"


def test_rollout_and_eval_share_their_estimate_defaults():
    from rpl_jax.commands.main import build_parser

    parser = build_parser()
    rollout = parser.parse_args(["rollout", "--env", "FetchReach"])
    evaluate = parser.parse_args(["eval", "RUN"])
    for flag in ("episodes", "num_envs", "seed"):
        assert getattr(rollout, flag) == getattr(evaluate, flag), flag


def test_shared_flags_have_help_and_seed_defaults_to_zero_everywhere():
    import argparse

    from rpl_jax.commands.main import build_parser

    parser = build_parser()
    subs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    seen = 0
    for name, sub in subs.choices.items():
        for action in sub._actions:
            if set(action.option_strings) & {"--episodes", "--num-envs", "--seed"}:
                seen += 1
                assert action.help, f"{name} {action.option_strings[0]} has no help text"
                if "--seed" in action.option_strings:
                    assert action.default == 0, name
    assert seen >= 8  # rollout, eval, render and tune share them


def test_help_is_plain_text(capsys):
    from rpl_jax.commands.main import build_parser, main

    subs = [a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction"][0]
    for command in [[]] + [[name] for name in subs.choices]:
        with pytest.raises(SystemExit):
            main([*command, "--help"])
        out = capsys.readouterr().out
        assert "usage: rpl-jax" in out
        for markup in ("``", ":func:", ":class:", ":mod:"):
            assert markup not in out, (command, markup)


def test_a_replay_buffer_larger_than_the_device_is_refused_before_allocating(tmp_path, monkeypatch, capsys):
    from rpl_jax import device_memory
    from rpl_jax.commands.main import main

    probe_cli.register()
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(probe_cli.tiny_config()))
    monkeypatch.setattr(device_memory, "device_memory_bytes", lambda: 2**10)  # a 1 KiB device
    run = tmp_path / "run"
    assert main(["train", str(cfg), "--seeds", "2", "--out", str(run)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the replay buffer needs" in err[0] and "a device holds 0.0 GiB" in err[0], err
    assert "lower train.num_envs, train.buffer_size" in err[0]
    assert not run.exists()  # nothing of the refused run stays behind
