"""``algo.residual_scale``: the env acts ``clip(f + c * r)``, the learner stays in r's units."""

import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.controller import Controller
from rpl_jax import config, controller_learning
from rpl_jax.testing.probe_envs import PointGoal
from rpl_jax.testing.reference import one_run
from rpl_jax.testing.tiny import actor_on, tiny_cfg, unguarded
from rpl_jax.train import init_train_state, make_policy, make_setup


def lin_fn(obs, params, differentiable):
    return jnp.clip(params["gain"] * (obs["desired_goal"] - obs["observation"]), -1.0, 1.0)


LIN = Controller("lin", lin_fn, {"gain": jnp.float32(0.5)}, ranges={"gain": (0.1, 2.0)})


def scaled_cfg(scale, **extra):
    return tiny_cfg("algo.residual=true", "env.controller=lin", **{"algo.residual_scale": scale, **extra})


def random_obs(n, key=1):
    k1, k2 = jax.random.split(jax.random.key(key))
    return {"observation": jax.random.normal(k1, (n, 2)), "achieved_goal": jnp.zeros((n, 2)),
            "desired_goal": jax.random.normal(k2, (n, 2))}


def policy_with_bias(scale, bias):
    """The deterministic residual policy whose actor outputs tanh(bias) everywhere."""
    cfg = scaled_cfg(scale)
    setup = make_setup(cfg, PointGoal(), LIN)
    ts = init_train_state(setup, jax.random.key(0), config.hparams(cfg, 2))
    actor = jax.tree_util.tree_map(lambda x: x, ts.algo.actor)
    actor["params"]["MLP_0"]["Dense_2"]["bias"] = jnp.asarray(bias, jnp.float32)
    return make_policy(setup, ts.replace(algo=ts.algo.replace(actor=actor)), True)


def test_the_env_acts_the_scaled_residual_and_the_buffer_keeps_the_learners_units():
    obs = random_obs(64)
    base = np.asarray(jax.vmap(LIN)(obs))
    r = np.tanh(np.float32([0.8, -0.4]))
    action, stored, _ = policy_with_bias(0.25, [0.8, -0.4])(obs, (), jax.random.key(3))
    np.testing.assert_allclose(np.asarray(action), np.clip(base + 0.25 * r, -1, 1), atol=1e-6)
    # The residual moves each action by at most the scale, where the classic one moves it by |r|.
    assert np.max(np.abs(np.asarray(action) - base)) <= 0.25 * np.max(np.abs(r)) + 1e-6
    classic, _, _ = policy_with_bias(1.0, [0.8, -0.4])(obs, (), jax.random.key(3))
    np.testing.assert_allclose(np.asarray(classic), np.clip(base + r, -1, 1), atol=1e-6)
    saturated = np.abs(np.clip(base + 0.25 * r, -1, 1) - base) < 0.25 * np.abs(r) - 1e-6
    assert saturated.any() and (~saturated).any()
    # The buffer keeps the actor's residual in its own units, also where the clip cut the action.
    np.testing.assert_allclose(np.asarray(stored), np.broadcast_to(r, base.shape), atol=1e-6)


def test_joint_training_sees_the_controller_through_the_scale():
    # A linear critic Q(x, r) = sum(w * r): d(-Q)/d(gain) = -w . d clip(f + c r)/d(gain) / c.
    obs = random_obs(16, key=4)
    obs["desired_goal"] = 0.2 * obs["desired_goal"]  # keep f + c r inside [-1, 1]
    obs["observation"] = 0.2 * obs["observation"]
    w = jnp.array([1.0, -2.0])
    algo = types.SimpleNamespace(act=lambda state, x, key, hp, det: jnp.full((16, 2), 0.1),
                                 q=lambda state, x, r: jnp.sum(w * r, -1)[None])
    phi = {"gain": jnp.float32(0.5)}

    def grad(scale):
        hp = config.hparams(scaled_cfg(scale), 2)
        value, g = jax.value_and_grad(controller_learning.loss)(phi, LIN, algo, None, jnp.zeros((16, 1)), obs, hp)
        return float(value), float(g["gain"])

    (v1, g1), (v2, g2) = grad(1.0), grad(0.25)
    np.testing.assert_allclose(v1, v2, rtol=1e-6)  # the critic is queried at the actor's r either way
    assert g1 != 0.0
    np.testing.assert_allclose(g2, 4.0 * g1, rtol=1e-5)


@pytest.mark.parametrize("value", [0.0, -0.5, 2.5, float("nan")])
def test_residual_scale_outside_its_range_is_one_clear_error(value):
    with pytest.raises(ValueError, match=r"algo.residual_scale: must be in \(0, 2\].*got"):
        scaled_cfg(value)


def test_residual_scale_needs_a_residual():
    with pytest.raises(ValueError, match=r"algo.residual_scale: 0.5 needs algo.residual: true"):
        tiny_cfg(**{"algo.residual_scale": 0.5})
    assert config.hparams(tiny_cfg(), 2).residual_scale == 1.0  # from-scratch keeps the default


def test_training_with_a_scaled_residual_runs_and_moves_the_actor():
    # TD3 with the residual bounded to 0.3 (one compile).
    from rpl_jax.train import make_train

    cfg = scaled_cfg(0.3, **{"algo.name": "td3"})
    with unguarded():  # the actor trains in epoch 0 and is kept
        trainer = one_run(make_train(cfg, PointGoal(), LIN))
        ts0 = actor_on(trainer.init(jax.random.key(0)))
        before = jax.tree_util.tree_map(np.asarray, ts0.algo.actor)  # the epoch donates its input
        ts, m = trainer.epoch(ts0)
    assert np.isfinite(float(m["critic_loss"])) and np.isfinite(float(m["actor_loss"]))
    assert float(m["skipped_updates"]) == 0.0
    moved = jax.tree_util.tree_map(lambda a, b: float(np.max(np.abs(np.asarray(a) - b))), ts.algo.actor, before)
    assert max(jax.tree_util.tree_leaves(moved)) > 0.0
