"""Stdout carries only what a command means to print: MJX's probe for its optional Warp backend
("Failed to import warp: ...") must not reach it, or ``--json`` output stops being JSON."""

import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_building_a_task_prints_nothing_on_stdout():
    code = "import envs; env = envs.make('FetchReach'); print('done')"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300,
                         env=dict(os.environ, JAX_PLATFORMS="cpu"))
    assert out.returncode == 0, out.stderr
    assert out.stdout == "done\n", out.stdout


def test_rollout_json_is_json():
    cmd = [sys.executable, "-m", "rpl_jax", "rollout", "--env", "FetchReach", "--controller", "p", "--episodes", "4",
           "--num-envs", "2", "--json"]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600,
                         env=dict(os.environ, JAX_PLATFORMS="cpu"))
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["success_rate"] == 1.0
    # Its progress goes to stderr: the compile, then the batches.
    assert "rollout: compiling the episode program, then 2 batch(es) of episodes" in out.stderr
    assert "rollout: batch 2/2 after" in out.stderr


def test_progress_lines_are_rate_limited_and_name_what_runs():
    import io

    from rpl_jax.rollout import progress_printer

    buf = io.StringIO()
    report = progress_printer("eval seed_1", every=10.0, stream=buf, compiles=False)
    for done, seconds in ((0, 0.0), (1, 2.0), (2, 4.0), (3, 13.0), (4, 14.0), (5, 15.0)):
        report(done, 5, seconds)
    assert buf.getvalue().splitlines() == [
        "eval seed_1: 5 batch(es) of episodes", "eval seed_1: batch 1/5 after 2 s (compile included)",
        "eval seed_1: batch 3/5 after 13 s, about 9 s left", "eval seed_1: batch 5/5 after 15 s, about 0 s left"]
