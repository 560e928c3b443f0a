"""Exported policies carry their controller's parameters: config overrides and learned values."""

import os

import jax
import numpy as np
import pytest
import yaml

import envs
from rpl_jax import config, export
from rpl_jax.controller_params import initial_phi
from rpl_jax.export import export_policies
from rpl_jax.testing import joint_probe
from rpl_jax.testing import reference
from rpl_jax.testing.reference import one_run
from rpl_jax.testing.tiny import actor_on, unguarded
from rpl_jax.train import make_policy, make_train


@pytest.fixture(scope="module", autouse=True)
def toy_task():
    # PointGoal with the toy controller, gain tunable (load_policy rebuilds both by name).
    envs.register("PointGoal", "rpl_jax.testing.probe_envs:PointGoal",
                  {"toy": "rpl_jax.testing.joint_probe:tunable_toy_controller",
                   "count_point": "rpl_jax.testing.stateful_probe:count_point"})


def trained(overrides, epochs=1):
    cfg = config.load(None, joint_probe.SMALL + ["env.name=PointGoal"] + overrides, check_env=False)
    env, ctrl = envs.make_with_controller("PointGoal", "toy")
    with unguarded():  # the classic path: the actor trains from epoch 0 and every epoch is kept
        trainer = one_run(make_train(cfg, env, ctrl))
        ts = actor_on(trainer.init(jax.random.key(0)))
        for _ in range(epochs):
            ts, _ = trainer.epoch(ts)
    return cfg, trainer.setup, ts


def assert_acts_like(path, setup, ts):
    _, policy_fn, cstate0 = export.load_policy(path)
    obs = reference.eval_venv(setup).reset(jax.random.key(5)).obs
    want, _, _ = make_policy(setup, ts, True)(obs, (), jax.random.key(0))
    got = jax.vmap(lambda o: policy_fn(o, cstate0, jax.random.key(0))[0])(obs)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7)


def test_exported_policy_acts_with_the_configured_controller_params(tmp_path):
    cfg, setup, ts = trained(["env.controller_params.gain=0.6"])
    assert setup.controller.params["gain"] == 0.6 != joint_probe.GAIN
    export.save_policy(str(tmp_path), cfg, ts.algo.actor, ts.norm, seed=0, epoch=1)
    assert_acts_like(str(tmp_path), setup, ts)


def test_exported_policy_acts_with_the_residual_scale_it_was_trained_with(tmp_path):
    cfg, setup, ts = trained(["algo.residual_scale=0.3"])
    obs = reference.eval_venv(setup).reset(jax.random.key(5)).obs
    _, residual, _ = make_policy(setup, ts, True)(obs, (), jax.random.key(0))
    assert np.abs(np.asarray(residual)).max() > 1e-3  # the actor has moved: the scale matters
    export.save_policy(str(tmp_path), cfg, ts.algo.actor, ts.norm, seed=0, epoch=1)
    assert_acts_like(str(tmp_path), setup, ts)


def test_exported_policy_acts_with_the_learned_controller_params(tmp_path):
    cfg, setup, ts = trained(["algo.train_controller=true", "algo.controller_lr=0.01"])
    assert abs(float(ts.algo.controller.phi["gain"]) - joint_probe.GAIN) > 1e-3
    export_policies(str(tmp_path), cfg, jax.tree_util.tree_map(lambda x: x[None], ts), [3], 1)
    path = str(tmp_path / "policy" / "seed_3")
    assert_acts_like(path, setup, ts)

    # An export without the learned values (older format) loads with the config's starting values.
    params = os.path.join(path, export.PARAMS_FILE)
    with np.load(params) as f:
        assert "controller/gain" in f.files
        kept = {k: f[k] for k in f.files if not k.startswith("controller/")}
    np.savez(params, **kept)
    meta_file = os.path.join(path, export.POLICY_FILE)
    meta = yaml.safe_load(open(meta_file))
    del meta["params_sha256"]  # an older export: no checksum either
    with open(meta_file, "w") as f:
        yaml.safe_dump(meta, f)
    start = ts.replace(algo=ts.algo.replace(controller=ts.algo.controller.replace(phi=initial_phi(setup.controller))))
    with pytest.warns(UserWarning, match="no learned controller parameters"):
        assert_acts_like(path, setup, start)


def test_exported_policy_of_a_stateful_controller_acts_from_the_state_it_is_given(tmp_path):
    import jax.numpy as jnp

    from rpl_jax.testing.tiny import tiny_cfg

    cfg = tiny_cfg("algo.name=ddpg", "algo.batch_size=64", "algo.residual=true", "env.name=PointGoal",
                   "env.controller=count_point", "train.num_envs=8", "train.eval.envs=8",
                   "train.buffer_size=800", "algo.actor_lr=0.01")
    env, ctrl = envs.make_with_controller("PointGoal", "count_point")
    with unguarded():  # the actor trains in epoch 0 and is kept
        trainer = one_run(make_train(cfg, env, ctrl))
        ts, _ = trainer.epoch(actor_on(trainer.init(jax.random.key(0))))
    export.save_policy(str(tmp_path), cfg, ts.algo.actor, ts.norm, seed=0, epoch=1)
    _, policy_fn, cstate0 = export.load_policy(str(tmp_path))
    assert float(cstate0["t"]) == 0.0
    obs = reference.eval_venv(trainer.setup).reset(jax.random.key(5)).obs
    cstate = {"t": jnp.full((8,), 3.0)}  # a later step: the controller's action depends on the state
    want, residual, want_state = make_policy(trainer.setup, ts, True)(obs, cstate, jax.random.key(0))
    assert np.any(np.asarray(residual) != 0.0)  # the actor moved, so its part of the action matters
    got, got_state = jax.vmap(lambda o, c: policy_fn(o, c, jax.random.key(0)))(obs, cstate)
    np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(np.asarray(got_state["t"]), np.asarray(want_state["t"]))


def test_export_replaces_a_policy_whole_and_recovers_from_a_killed_one(tmp_path):
    cfg, setup, ts = trained([])
    path = str(tmp_path / "policy" / "seed_0")
    export.save_policy(path, cfg, ts.algo.actor, ts.norm, seed=0, epoch=1)
    with open(os.path.join(path, "eval.json"), "w") as f:  # `rpl-jax eval` on one policy writes here
        f.write("{}")
    # A killed export left a half-written new directory, and one killed between its renames
    # left the previous policy aside: the next export clears the first and keeps eval.json.
    os.makedirs(str(tmp_path / "policy" / ".seed_0.tmp-1"))
    export.save_policy(path, cfg, ts.algo.actor, ts.norm, seed=0, epoch=2)
    assert sorted(os.listdir(tmp_path / "policy")) == ["seed_0"]
    assert sorted(os.listdir(path)) == ["eval.json", export.PARAMS_FILE, export.POLICY_FILE]
    assert export.read_meta(path)["epoch"] == 2
    os.rename(path, str(tmp_path / "policy" / ".seed_0.old-7"))
    export.save_policy(str(tmp_path / "policy" / "seed_1"), cfg, ts.algo.actor, ts.norm, seed=1, epoch=2)
    export.save_policy(path, cfg, ts.algo.actor, ts.norm, seed=0, epoch=3)
    assert sorted(os.listdir(tmp_path / "policy")) == ["seed_0", "seed_1"]
    assert "eval.json" in os.listdir(path) and export.read_meta(path)["epoch"] == 3
    assert_acts_like(path, setup, ts)
