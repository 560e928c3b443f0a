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
    cmd = [sys.executable, "-m", "rpl_jax", "rollout", "--env", "FetchReach", "--controller", "p", "--episodes", "2",
           "--num-envs", "2", "--json"]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600,
                         env=dict(os.environ, JAX_PLATFORMS="cpu"))
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["success_rate"] == 1.0
