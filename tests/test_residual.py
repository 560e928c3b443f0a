import jax
import jax.numpy as jnp
import numpy as np
import pytest

from probe_envs import PointGoal
from rpl_jax import config
from rpl_jax.controller import Controller
from rpl_jax.normalizer import update_stats
from rpl_jax.residual import burn_in_step, init_burn_in, init_cstate, reset_cstate
from rpl_jax.train import init_train_state, make_policy, make_setup, make_train


def toy_fn(obs, params, differentiable):
    return jnp.clip(params["gain"] * (obs["desired_goal"] - obs["observation"]), -1.0, 1.0)


TOY = Controller("toy", toy_fn, {"gain": jnp.float32(3.7)})


def residual_cfg(algo, **extra):
    over = [f"algo.name={algo}", "algo.hidden=16", "algo.depth=2", "algo.batch_size=32", "algo.residual=true",
            "env.controller=toy", "train.num_envs=4", "train.num_eval_envs=4", "train.cycles_per_epoch=2",
            "train.updates_per_cycle=5", "train.buffer_size=400"]
    return config.load(None, over + [f"{k}={v}" for k, v in extra.items()], check_env=False)


@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac"])
def test_residual_policy_is_the_controller_at_init(algo):
    env = PointGoal()
    setup = make_setup(residual_cfg(algo), env, TOY)
    ts = init_train_state(setup, jax.random.key(0), config.hparams(setup.cfg, env.action_size))
    obs = {"observation": jax.random.normal(jax.random.key(1), (64, 2)),
           "achieved_goal": jnp.zeros((64, 2)), "desired_goal": jax.random.normal(jax.random.key(2), (64, 2))}
    # Non-trivial normaliser statistics: the residual must still be exactly 0.
    norm = {"observation": update_stats(ts.norm["observation"], 3.0 * obs["observation"] + 1.0),
            "goal": update_stats(ts.norm["goal"], obs["desired_goal"] - 2.0)}
    action, residual, _ = make_policy(setup, ts.replace(norm=norm), True)(obs, (), jax.random.key(3))
    expected = jax.vmap(TOY)(obs)
    assert np.array_equal(np.asarray(action), np.asarray(expected))
    assert not np.any(np.asarray(residual))
    # The exploring policy does move away from the controller.
    explored, _, _ = make_policy(setup, ts, False)(obs, (), jax.random.key(3))
    assert not np.array_equal(np.asarray(explored), np.asarray(expected))


def test_burn_in_gate_opens_only_when_the_loss_settles():
    beta = jnp.float32(0.005)
    state = init_burn_in(True)
    assert not bool(state.actor_on) and int(state.start_epoch) == -1
    state = burn_in_step(state, jnp.float32(1.0), jnp.int32(0), beta)  # no previous loss: stays shut
    assert not bool(state.actor_on)
    state = burn_in_step(state, jnp.float32(0.9), jnp.int32(1), beta)  # |delta| = 0.1
    assert not bool(state.actor_on)
    state = burn_in_step(state, jnp.float32(0.896), jnp.int32(2), beta)  # |delta| = 0.004 < beta
    assert bool(state.actor_on) and int(state.start_epoch) == 3
    state = burn_in_step(state, jnp.float32(5.0), jnp.int32(3), beta)  # never closes, start kept
    assert bool(state.actor_on) and int(state.start_epoch) == 3
    assert not bool(init_burn_in(True).actor_on) and bool(init_burn_in(False).actor_on)


def test_burn_in_freezes_the_actor_inside_the_jitted_epoch():
    cfg = residual_cfg("ddpg", **{"algo.burn_in": "true", "algo.burn_in_beta": 1e9})
    trainer = make_train(cfg, PointGoal(), TOY)
    ts = trainer.init(jax.random.key(0))
    actor0 = jax.tree_util.tree_map(np.asarray, ts.algo.actor)
    critic0 = jax.tree_util.tree_map(np.asarray, ts.algo.critic)
    flags = []
    for epoch in range(3):
        ts, m = trainer.epoch(ts)
        flags.append((float(m["actor_on"]), int(m["actor_start_epoch"])))
        if epoch == 1:  # two frozen epochs: the actor has not moved, the critic has
            same = jax.tree_util.tree_map(lambda a, b: np.array_equal(a, np.asarray(b)), actor0, ts.algo.actor)
            assert all(jax.tree_util.tree_leaves(same))
            moved = jax.tree_util.tree_map(lambda a, b: np.array_equal(a, np.asarray(b)), critic0, ts.algo.critic)
            assert not all(jax.tree_util.tree_leaves(moved))
    # Epoch 0 has no previous loss; epoch 1's delta < beta opens the gate for epoch 2.
    assert flags == [(0.0, -1), (0.0, 2), (1.0, 2)]
    assert int(ts.burn_in.start_epoch) == 2
    changed = jax.tree_util.tree_map(lambda a, b: np.array_equal(a, np.asarray(b)), actor0, ts.algo.actor)
    assert not all(jax.tree_util.tree_leaves(changed))


def test_controller_state_resets_at_episode_ends():
    stateful = Controller("count", lambda o, p, d, c, k: (jnp.zeros(2), c + 1), {}, stateful=True,
                          init_state_fn=lambda: jnp.zeros((), jnp.int32))
    cstate = init_cstate(stateful, 3) + 5
    out = reset_cstate(stateful, cstate, jnp.array([0.0, 1.0, 0.0]))
    np.testing.assert_array_equal(out, [5, 0, 5])
    assert init_cstate(None, 3) == ()
