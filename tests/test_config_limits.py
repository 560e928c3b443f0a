"""Validation stays fast and readable: a shipped config validates without importing MuJoCo or
MJX (and without JAX where no controller is consulted), task options are checked by the light
options modules, an error echoes a value cut to a readable length, and a sweep file names its
base config and keeps its grid to at most ``sweep.MAX_POINTS`` points."""

import glob
import json
import os
import subprocess
import sys

import pytest
import yaml

import envs
from envs.validation import SHOWN_CHARS
from rpl_jax import config, sweep
from rpl_jax.config.files import read_config

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIGS = sorted(os.path.relpath(p, ROOT) for p in glob.glob(os.path.join(ROOT, "configs", "**", "*.yaml"),
                                                              recursive=True))

PROBE = r"""
import json, os, sys, time
import envs
from rpl_jax import config, sweep
out = {}
plain = set(json.loads(sys.argv[2]))
for path in json.loads(sys.argv[1]):
    if path not in plain:  # a config that consults a controller imports JAX: not timed as its check
        import jax.numpy
    t0 = time.process_time()
    raw = config.read_yaml(path)
    if "grid" in raw:
        sweep.load_sweep(path)
    else:
        cfg = config.load(path)
        envs.check_options(cfg.env.name, cfg.env.overrides)  # what `train` checks of the task
    out[path] = {"cpu_s": time.process_time() - t0, "jax": "jax" in sys.modules, "mujoco": "mujoco" in sys.modules}
print(json.dumps(out))
"""


def test_shipped_configs_validate_without_importing_physics():
    # Without JAX_PLATFORMS: the backend is found without jax where no accelerator plugin is installed.
    env = {k: v for k, v in os.environ.items() if k != "JAX_PLATFORMS"}
    # Those that consult a controller (controller_params, set by the file or its `base:` chain;
    # the pusher's masked joints) import JAX; last.
    consult = [p for p in CONFIGS if "controller_params" in (read_config(os.path.join(ROOT, p)).get("env") or {})
               or "pusher" in p]
    order = [p for p in CONFIGS if p not in consult] + consult
    plain = [p for p in CONFIGS if p not in consult]
    proc = subprocess.run([sys.executable, "-c", PROBE, json.dumps(order), json.dumps(plain)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert not any(v["mujoco"] for v in got.values()), got
    assert not any(got[p]["jax"] for p in order if p not in consult), got
    # Process CPU time (robust to other load on the machine): under 2 s each on a 2-core CPU.
    assert all(v["cpu_s"] < 2.0 for v in got.values()), got


def test_task_options_are_checked_without_building_the_task():
    from envs.fetch import options as fetch_options

    with pytest.raises(ValueError, match=r"invalid task config: friction_range must be >= 0.0"):
        envs.check_options("FetchPush", {"friction_range": [-0.5, 1.0]})
    with pytest.raises(ValueError, match=r"unknown task option\(s\): 'reward_typ' \(did you mean 'reward_type'\?\)"):
        envs.check_options("FetchSlide", {"reward_typ": "dense"})
    with pytest.raises(ValueError, match="tau_max must exceed breakaway_torque_range high"):
        envs.check_options("ScrewCapTighten", {"tau_max": 0.3})
    with pytest.raises(ValueError, match="unknown env"):
        envs.check_options("FetchPusj", {})
    envs.check_options("FetchSlide", {"reward_type": "dense"})
    assert fetch_options.TASKS["FetchSlide"][1]["solver_iterations"] == 8
    assert set(envs._OPTIONS) <= set(envs.names())


def test_an_echoed_value_is_cut_to_a_readable_length(tmp_path):
    blob = "x" * 10_000
    with pytest.raises(ValueError) as info:
        config.from_dict({"algo": {"hidden": blob, "name": blob}, "train": {blob: 1}}, check_env=False)
    lines = str(info.value).splitlines()[1:]
    assert len(lines) == 3 and all(len(line) < SHOWN_CHARS + 600 for line in lines), [len(x) for x in lines]
    assert all("... (10,00" in line for line in lines)
    with pytest.raises(ValueError) as info:
        config.apply_overrides({}, [f"algo.hidden={'[' * 1000}"])
    assert len(str(info.value)) < SHOWN_CHARS + 300 and "is nested too deeply to read" in str(info.value)
    with pytest.raises(ValueError) as info:
        config.apply_overrides({}, [f"algo.hidden={blob}: [1"])
    assert len(str(info.value)) < SHOWN_CHARS + 300 and "... (10,0" in str(info.value)
    path = tmp_path / "s.yaml"
    (tmp_path / "base.yaml").write_text("env: {name: FetchReach}\n")
    path.write_text(yaml.safe_dump({"base": "base.yaml", "grid": {"algo.actor_lr": blob}}))
    with pytest.raises(ValueError) as info:
        sweep.load_sweep(str(path))
    assert len(str(info.value)) < SHOWN_CHARS + 300 + len(str(path)), len(str(info.value))


def test_a_sweep_without_base_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "nobase.yaml"
    path.write_text(yaml.safe_dump({"seeds": 2, "grid": {"algo.actor_lr": [1e-3, 3e-4]}}))
    with pytest.raises(ValueError, match=rf"sweep error\(s\) in {path}:\n  base: missing; a sweep names the config"):
        sweep.load_sweep(str(path))


def test_a_sweep_grid_over_the_limit_is_one_error_naming_the_count(tmp_path):
    (tmp_path / "base.yaml").write_text("env: {name: FetchReach}\n")
    path = tmp_path / "big.yaml"
    grid = {"algo.actor_lr": [1e-4 * (i + 1) for i in range(101)], "train.seed": list(range(100)),
            "algo.gamma": [0.9, 0.95, 0.98]}
    path.write_text(yaml.safe_dump({"base": "base.yaml", "grid": grid}, sort_keys=False))
    with pytest.raises(ValueError) as info:
        sweep.load_sweep(str(path))  # refused before any of its 30,300 points is made
    assert str(info.value) == (f"{path}: grid: 30,300 points (101 x 100 x 3), more than a sweep may have "
                               f"({sweep.MAX_POINTS:,}); split it into several sweep files")
