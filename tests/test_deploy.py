"""`rpl-jax export`: the ONNX model and the jax.export artifact act as the JAX policy does.

The policies are made, not trained: a fresh actor with random weights (its last layer starts at
zero, which would hide the residual) and normaliser statistics, saved with ``save_policy``.
"""

import json
import os

import jax
import numpy as np
import pytest

import envs
from rpl_jax import config, deploy
from rpl_jax.commands import main as cli
from rpl_jax.export import save_policy
from rpl_jax.normalizer import RunningStats
from rpl_jax.testing.tiny import tiny_cfg
from rpl_jax.train import init_norm, make_setup

ROWS = 10_000  # observations each export is compared on


def random_policy(path, env_name, controller, seed=0):
    """A residual policy of ``env_name`` over ``controller`` with random actor weights and
    normaliser statistics, saved at ``path``."""
    cfg = tiny_cfg(f"env.name={env_name}", f"env.controller={controller}", "algo.residual=true",
                   "algo.residual_scale=0.5")
    env, ctrl = envs.make_with_controller(env_name, controller, **cfg.env.overrides)
    setup = make_setup(cfg, env, ctrl)
    hp = config.hparams(cfg, env.action_size)
    actor = setup.algo.init(jax.random.key(seed), setup.x_dim, hp).actor
    leaves, tree = jax.tree_util.tree_flatten(actor)
    keys = jax.random.split(jax.random.key(seed + 1), len(leaves))
    actor = tree.unflatten([x + 0.3 * jax.random.normal(k, x.shape) for x, k in zip(leaves, keys)])
    rng = np.random.default_rng(seed)

    def stats(s):  # what 100 observations around the Fetch workspace would give
        mean = np.float32(1.0) + 0.3 * rng.standard_normal(s.mean.shape).astype(np.float32)
        var = (0.05 + 0.1 * rng.random(s.mean.shape)).astype(np.float32)
        return RunningStats(count=np.float32(100.0), mean=mean, m2=100.0 * var)

    norm = {k: stats(v) for k, v in init_norm(setup).items()}
    return save_policy(str(path), cfg, actor, norm, seed=0, epoch=0)


@pytest.fixture(scope="module")
def reach(tmp_path_factory):
    """FetchReach over its P controller (goal-conditioned, stateless)."""
    path = random_policy(tmp_path_factory.mktemp("reach") / "policy" / "seed_0", "FetchReach", "p")
    return path, deploy.build(path)


@pytest.fixture(scope="module")
def slide(tmp_path_factory):
    """FetchSlide over slap (a stateful controller: it latches the puck and counts steps)."""
    path = random_policy(tmp_path_factory.mktemp("slide") / "policy", "FetchSlide", "slap")
    return path, deploy.build(path)


def within(diffs, tol):
    assert diffs and max(diffs.values()) <= tol, diffs


def test_the_contract_names_the_goal_keys_and_the_controller_state(reach, slide):
    _, dp = reach
    assert [s["name"] for s in dp.inputs] == ["observation", "achieved_goal", "desired_goal"]
    assert [s["shape"] for s in dp.inputs] == [[10], [3], [3]] and dp.num_obs == 3
    assert dp.outputs == [{"name": "action", "shape": [4], "dtype": "float32"}] and dp.initial_state == {}
    _, dp = slide
    state = ["armed", "latched", "puck0", "released", "t"]
    assert [s["name"] for s in dp.inputs[3:]] == [f"state.{k}" for k in state]
    assert [s["name"] for s in dp.outputs] == ["action"] + [f"next_state.{k}" for k in state]
    assert dp.initial_state["state.puck0"] == [0.0, 0.0, 0.0]


def test_jax_export_round_trip_matches_the_policy(reach, slide, tmp_path):
    for name, (_, dp) in (("reach", reach), ("slide", slide)):
        out = str(tmp_path / f"{name}.jaxexport")
        deploy.export_jax(dp, out)
        inputs = deploy.sample_inputs(dp, ROWS)
        within(deploy.max_differences(dp, deploy.load_jax(out), inputs), 1e-6)
    # The residual acts: the policy differs from its controller alone.
    _, dp = reach
    inputs = deploy.sample_inputs(dp, 64)
    action = np.asarray(jax.jit(dp.reference)(*inputs)[0])
    assert np.all(np.abs(action) <= 1.0) and np.ptp(action) > 0.1


def test_onnx_round_trip_matches_the_policy(reach, slide, tmp_path):
    pytest.importorskip("jax2onnx", reason="the onnx extra is not installed (pip install 'rpl_jax[onnx]')")
    pytest.importorskip("onnxruntime", reason="the onnx extra is not installed (pip install 'rpl_jax[onnx]')")
    for name, (_, dp) in (("reach", reach), ("slide", slide)):
        out = str(tmp_path / f"{name}.onnx")
        deploy.export_onnx(dp, out)
        inputs = deploy.sample_inputs(dp, ROWS)
        assert len(inputs[0]) == ROWS
        within(deploy.max_differences(dp, deploy.load_onnx(out), inputs), 1e-5)


def test_cli_writes_the_file_and_its_sidecar(reach, tmp_path, capsys):
    path, _ = reach
    out = str(tmp_path / "sub" / "reach.jaxexport")
    run_dir = os.path.dirname(os.path.dirname(path))
    assert cli.main(["export", run_dir, "--format", "jax", "--out", out, "--check", "200"]) == 0
    printed = capsys.readouterr().out
    assert "observation [batch, 10]" in printed and "checked on 200 observations" in printed
    sig = json.load(open(deploy.signature_path(out)))
    assert sig["format"] == "jax" and sig["source"]["env"] == "FetchReach" and sig["source"]["controller"] == "p"
    assert [s["name"] for s in sig["inputs"]] == ["observation", "achieved_goal", "desired_goal"]
    assert sig["inputs"][0]["shape"] == ["batch", 10] and sig["outputs"][0]["shape"] == ["batch", 4]
    assert sig["check"]["rows"] == 200 and sig["check"]["max_abs_diff"]["action"] <= 1e-6
    # Plain JAX runs it: no rpl_jax involved.
    from jax import export

    exported = export.deserialize(bytearray(open(out, "rb").read()))
    action = exported.call(*(np.zeros((2, *s["shape"][1:]), np.float32) for s in sig["inputs"]))[0]
    assert action.shape == (2, 4)


def test_a_stochastic_controller_is_refused_by_name(tmp_path):
    path = random_policy(tmp_path / "policy", "FetchPickAndPlace", "sticky")
    with pytest.raises(ValueError, match="controller 'sticky' .*draws random numbers"):
        deploy.build(path)


def test_bad_requests_fail_in_one_line_before_any_work(reach, tmp_path, capsys, monkeypatch):
    path, _ = reach
    monkeypatch.setattr(deploy, "build", lambda *a: pytest.fail("a bad request reached build"))
    with pytest.raises(SystemExit) as e:
        cli.main(["export", path, "--format", "tflite", "--out", str(tmp_path / "p")])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "invalid choice: 'tflite'" in err

    existing = tmp_path / "p.onnx"
    existing.write_text("")
    sidecar_only = tmp_path / "q.onnx"
    open(deploy.signature_path(str(sidecar_only)), "w").close()
    cases = [
        ([str(tmp_path), "--format", "jax", "--out", str(tmp_path / "x")], "no exported policy"),
        ([str(tmp_path / "missing"), "--format", "jax", "--out", str(tmp_path / "x")], "no such file or directory"),
        ([path, "--format", "onnx", "--out", str(existing)], "the file exists"),
        ([path, "--format", "jax", "--out", str(sidecar_only)], "q.onnx.json: the file exists"),
        ([path, "--format", "jax", "--out", str(tmp_path)], "is a directory"),
    ]
    for argv, message in cases:
        assert cli.main(["export", *argv]) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("rpl-jax export: error: ") and message in err, err
    assert not os.path.exists(tmp_path / "x")


def test_an_export_beyond_the_tolerance_fails_its_check(reach, tmp_path, capsys, monkeypatch):
    path, _ = reach
    monkeypatch.setattr(deploy, "max_differences", lambda *a: {"action": 0.5})
    out = tmp_path / "reach.jaxexport"
    assert cli.main(["export", path, "--format", "jax", "--out", str(out), "--check", "10"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "differs from the JAX policy by up to 0.5, more than 1e-05" in err, err
    assert out.exists() and os.path.exists(deploy.signature_path(str(out)))  # kept, to inspect
