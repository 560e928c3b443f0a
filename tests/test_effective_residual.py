"""``algo.effective_residual``: the buffer stores, and the losses value, the residual that acts."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.controller import Controller
from rpl_jax import config
from rpl_jax.algos.common import Batch, through_clip
from rpl_jax.algos.ddpg import actor_loss_fn
from rpl_jax.networks import Critic, DeterministicActor
from rpl_jax.residual import fresh_base
from rpl_jax.testing.probe_envs import PointGoal
from rpl_jax.testing.reference import one_run
from rpl_jax.testing.tiny import tiny_cfg
from rpl_jax.train import init_train_state, make_policy, make_setup, make_train


def sat_fn(obs, params, differentiable):
    # Saturates wherever the goal is more than 1 / gain away: most of a random batch.
    return jnp.clip(params["gain"] * (obs["desired_goal"] - obs["observation"]), -1.0, 1.0)


SAT = Controller("sat", sat_fn, {"gain": jnp.float32(20.0)})


def cfg_for(algo, effective=True, **extra):
    return tiny_cfg(f"algo.name={algo}", "algo.residual=true", "env.controller=sat",
                    **{"algo.effective_residual": effective, "algo.residual_scale": 1.0, **extra})


def random_obs(n, key=1):
    k1, k2 = jax.random.split(jax.random.key(key))
    return {"observation": jax.random.normal(k1, (n, 2)), "achieved_goal": jnp.zeros((n, 2)),
            "desired_goal": jax.random.normal(k2, (n, 2))}


def test_through_clip_values_and_gradients():
    r = jnp.array([0.3, 0.3, -0.3, 0.5])
    base = jnp.array([1.0, 0.2, -1.0, 0.8])
    np.testing.assert_allclose(np.asarray(through_clip(r, base)), [0.0, 0.3, 0.0, 0.2], atol=1e-7)
    grad = jax.grad(lambda x: jnp.sum(through_clip(x, base)))(r)
    # Pushed further into saturation: no gradient; inside the range: the identity.
    np.testing.assert_array_equal(np.asarray(grad), [0.0, 1.0, 0.0, 0.0])
    assert through_clip(r, None) is r


def test_the_exploring_policy_stores_the_residual_that_acted():
    obs = random_obs(64)
    policies = {}
    for effective in (False, True):
        cfg = cfg_for("ddpg", effective)
        setup = make_setup(cfg, PointGoal(), SAT)
        ts = init_train_state(setup, jax.random.key(0), config.hparams(cfg, 2))
        policies[effective] = make_policy(setup, ts, False)(obs, (), jax.random.key(3))
    (a0, r0, _), (a1, r1, _) = policies[False], policies[True]
    np.testing.assert_array_equal(np.asarray(a0), np.asarray(a1))  # the same actions either way
    base = jax.vmap(SAT)(obs)
    np.testing.assert_array_equal(np.asarray(r1), np.asarray(a1 - base))
    saturated = np.abs(np.asarray(base)) == 1.0
    assert saturated.mean() > 0.5
    # The exploring residual is clipped away where the controller saturates on its side.
    wasted = saturated & (np.sign(np.asarray(r0)) == np.sign(np.asarray(base)))
    assert wasted.any() and np.all(np.asarray(r1)[wasted] == 0.0) and np.all(np.asarray(r0)[wasted] != 0.0)


def test_fresh_base_is_the_controller_on_the_sampled_observations():
    obs = random_obs(32, key=5)
    np.testing.assert_array_equal(np.asarray(fresh_base(SAT, obs)), np.asarray(jax.vmap(SAT)(obs)))


def test_actor_gets_no_critic_gradient_where_the_controller_saturates():
    actor, critic = DeterministicActor((16, 16), 2, True), Critic((16, 16), num_critics=1)
    x = jax.random.normal(jax.random.key(0), (32, 6))
    pa = actor.init(jax.random.key(1), x)
    # Residual tanh(0.5) > 0 in both dimensions everywhere (last layer: zero kernel, bias 0.5).
    pa["params"]["MLP_0"]["Dense_2"]["bias"] = jnp.full((2,), 0.5)
    pc = critic.init(jax.random.key(2), x, jnp.zeros((32, 2)))
    hp = config.hparams(cfg_for("ddpg", **{"algo.action_l2": 0.0}), 2)
    zeros = jnp.zeros((32,))
    loss = actor_loss_fn(actor, critic)

    def grads(base):
        batch = Batch(x=x, action=jnp.zeros((32, 2)), reward=zeros, terminated=zeros, next_x=x, base=base)
        return jax.tree_util.tree_leaves(jax.grad(loss)(pa, pc, batch, hp))

    # Both dimensions saturated at +1: the positive residual acts nowhere, nothing to follow.
    assert all(np.all(np.asarray(g) == 0.0) for g in grads(jnp.ones((32, 2))))
    # The classic path (no base) and an unsaturated base do move the actor.
    assert any(np.any(np.asarray(g) != 0.0) for g in grads(None))
    assert any(np.any(np.asarray(g) != 0.0) for g in grads(jnp.zeros((32, 2))))


@pytest.mark.parametrize("algo", ["ddpg", "sac"])
def test_training_with_the_effective_residual_runs_and_learns_finite_values(algo):
    cfg = cfg_for(algo)
    trainer = one_run(make_train(cfg, PointGoal(), SAT))
    ts, m = trainer.epoch(trainer.init(jax.random.key(0)))
    assert np.isfinite(float(m["critic_loss"])) and np.isfinite(float(m["actor_loss"]))
    assert float(m["skipped_updates"]) == 0.0


def test_effective_residual_needs_a_residual_and_no_joint_training():
    with pytest.raises(ValueError, match=r"algo.effective_residual: true needs algo.residual: true"):
        config.load(None, ["algo.effective_residual=true"], check_env=False)
    with pytest.raises(ValueError, match=r"algo.effective_residual: not supported together with algo.train_controller"):
        cfg_for("ddpg", **{"algo.train_controller": "true"})
