"""benchmarks/compile_flags.py: a flag set XLA rejects becomes a failed row; a bad config fails first."""

import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPT = os.path.join(HERE, "..", "benchmarks", "compile_flags.py")
CONFIG = os.path.join(HERE, "..", "configs", "fetch_push", "rpl_ddpg_her.yaml")


def run(*args):
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    env.pop("XLA_FLAGS", None)  # the test session's flags would be appended to each set
    return subprocess.run([sys.executable, SCRIPT, CONFIG, *args], env=env, capture_output=True, text=True,
                          timeout=300)


def test_unknown_flag_is_a_failed_row_with_xlas_message(tmp_path):
    out = tmp_path / "flags.json"
    done = run("--seeds", "1", "--flags=--xla_no_such_flag_here=1", "--out", str(out))
    assert done.returncode == 0, done.stderr[-2000:]
    (row,) = json.loads(out.read_text())["rows"]
    assert row["flags"] == "--xla_no_such_flag_here=1" and not row["ok"]
    assert "Unknown flag in XLA_FLAGS: --xla_no_such_flag_here=1" in row["error"]


def test_bad_config_fails_before_any_child(tmp_path):
    out = tmp_path / "flags.json"
    done = run("--flags=--xla_no_such_flag_here=1", "--set", "train.num_envs=-3", "--out", str(out))
    assert done.returncode != 0
    assert "train.num_envs" in done.stderr and "-3" in done.stderr
    assert not out.exists()
