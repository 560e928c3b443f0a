"""Every ``python3 -m rpl_jax`` command of the GPU job files (``benchmarks/jobs/*.jobs``) parses,
and every ``train`` line's config with its ``--set`` overrides validates, on the CPU and as a
GPU would resolve it (its ``accelerator:`` block): a job that fails at its arguments costs a
GPU machine's start-up and returns nothing."""

import glob
import os
import shlex

import jax
import pytest

from rpl_jax import config
from rpl_jax.commands.main import build_parser

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHELL_OPERATORS = {"&&", "||", ";", "&", "|"}
PREFIX = ["python3", "-m", "rpl_jax"]


def commands():
    """``(job id, argv)`` of every ``python3 -m rpl_jax`` command in the job files (commands
    that read shell variables are left out: their arguments are not known here)."""
    found = []
    for path in sorted(glob.glob(os.path.join(ROOT, "benchmarks", "jobs", "*.jobs"))):
        for number, line in enumerate(open(path, encoding="utf-8"), 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            name, command = line.split(" ", 1)
            if "$" in command:
                continue
            tokens = shlex.split(command.replace("{RUNS}", "/tmp/runs"))
            for i in range(len(tokens) - len(PREFIX) + 1):
                if tokens[i:i + len(PREFIX)] == PREFIX:
                    rest = tokens[i + len(PREFIX):]
                    end = next((k for k, t in enumerate(rest) if t in SHELL_OPERATORS), len(rest))
                    found.append((f"{os.path.basename(path)}:{number}:{name}", rest[:end]))
    return found


COMMANDS = commands()


def test_the_job_files_have_commands():
    assert len(COMMANDS) > 20, COMMANDS


@pytest.mark.parametrize("job, argv", COMMANDS, ids=[job for job, _ in COMMANDS])
def test_a_job_command_parses_and_its_config_validates(job, argv, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    try:
        args = build_parser().parse_args(argv)
    except SystemExit:
        pytest.fail(f"{job}: rpl-jax rejects its arguments: {capsys.readouterr().err.strip()}")
    if args.command != "train" or getattr(args, "resume", None):
        return
    config.load(args.config, args.overrides)
    monkeypatch.setattr(jax, "default_backend", lambda: "gpu")
    config.load(args.config, args.overrides)
