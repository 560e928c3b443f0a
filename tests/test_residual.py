import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rpl_jax.testing.probe_envs import PointGoal
from rpl_jax import config
from rpl_jax.controller import Controller
from rpl_jax.normalizer import update_stats
from rpl_jax.residual import burn_in_step, init_burn_in, init_cstate, reset_cstate
from rpl_jax.algos.common import warmup_scale
from rpl_jax.train import actor_lr_ramp, init_train_state, make_policy, make_setup, make_train
from rpl_jax.testing.tiny import tiny_cfg


def toy_fn(obs, params, differentiable):
    return jnp.clip(params["gain"] * (obs["desired_goal"] - obs["observation"]), -1.0, 1.0)


TOY = Controller("toy", toy_fn, {"gain": jnp.float32(3.7)})


def residual_cfg(algo, **extra):
    return tiny_cfg(f"algo.name={algo}", "algo.residual=true", "env.controller=toy", **extra)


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
    # A minimum burn-in length holds the gate shut although the loss has settled.
    state = init_burn_in(True)
    for epoch, loss in enumerate([1.0, 1.001, 1.002, 1.003]):
        state = burn_in_step(state, jnp.float32(loss), jnp.int32(epoch), beta, jnp.float32(3))
        assert bool(state.actor_on) == (epoch >= 2), epoch
    assert int(state.start_epoch) == 3


def test_burn_in_cap_opens_the_gate_on_a_loss_that_never_settles():
    beta = jnp.float32(0.005)
    losses = [1.0, 1.5, 1.9, 1.8, 2.0, 1.9, 2.1]  # a noisy plateau: every |delta| >= 0.1
    for cap, start in [(0, -1), (4, 4), (1, 1)]:
        state = init_burn_in(True)
        flags = []
        for epoch, loss in enumerate(losses):
            state = burn_in_step(state, jnp.float32(loss), jnp.int32(epoch), beta, jnp.float32(0), cap)
            flags.append(bool(state.actor_on))
        assert int(state.start_epoch) == start, cap
        # Open from epoch `start` on (the state after epoch e gates epoch e + 1), never closed.
        assert flags == [start != -1 and e + 1 >= start for e in range(len(losses))], cap


def test_not_rising_rule_opens_where_the_loss_stops_rising():
    beta = jnp.float32(0.005)
    # Rising, then a noisy plateau: the seed's |delta| < beta never holds; not_rising opens
    # after the first epoch that did not rise (epoch 3: 1.9 -> 1.8), and a fall counts.
    losses = [1.0, 1.5, 1.9, 1.8, 2.0, 1.9, 2.1]
    for rule, start in [("seed", -1), ("not_rising", 4)]:
        state = init_burn_in(True)
        for epoch, loss in enumerate(losses):
            state = burn_in_step(state, jnp.float32(loss), jnp.int32(epoch), beta, jnp.float32(0), 0, rule)
        assert int(state.start_epoch) == start, rule
    # A small rise (< beta) counts as settled under both rules; a rise of beta or more under neither.
    for rule in ("seed", "not_rising"):
        state = burn_in_step(init_burn_in(True), jnp.float32(1.0), jnp.int32(0), beta, rule=rule)
        assert not bool(burn_in_step(state, jnp.float32(1.006), jnp.int32(1), beta, rule=rule).actor_on)
        assert bool(burn_in_step(state, jnp.float32(1.004), jnp.int32(1), beta, rule=rule).actor_on)
    with pytest.raises(ValueError, match="burn-in rule must be 'seed' or 'not_rising', got 'falling'"):
        burn_in_step(init_burn_in(True), jnp.float32(1.0), jnp.int32(0), beta, rule="falling")


def test_burn_in_freezes_the_actor_inside_the_jitted_epoch():
    cfg = residual_cfg("ddpg", **{"algo.burn_in": "true", "algo.burn_in_beta": 1e9})
    trainer = make_train(cfg, PointGoal(), TOY)
    ts = trainer.init(jax.random.key(0))
    actor0 = jax.tree_util.tree_map(np.asarray, ts.algo.actor)
    critic0 = jax.tree_util.tree_map(np.asarray, ts.algo.critic)
    flags, losses, deltas = [], [], []
    for epoch in range(3):
        ts, m = trainer.epoch(ts)
        flags.append((float(m["actor_on"]), int(m["actor_start_epoch"])))
        losses.append(float(m["critic_loss"]))
        deltas.append(float(m["burn_in_delta"]))
        if epoch == 1:  # two frozen epochs: the actor has not moved, the critic has
            same = jax.tree_util.tree_map(lambda a, b: np.array_equal(a, np.asarray(b)), actor0, ts.algo.actor)
            assert all(jax.tree_util.tree_leaves(same))
            moved = jax.tree_util.tree_map(lambda a, b: np.array_equal(a, np.asarray(b)), critic0, ts.algo.critic)
            assert not all(jax.tree_util.tree_leaves(moved))
    # Epoch 0 has no previous loss; epoch 1's delta < beta opens the gate for epoch 2.
    assert flags == [(0.0, -1), (0.0, 2), (1.0, 2)]
    assert int(ts.burn_in.start_epoch) == 2
    # burn_in_delta is the signed change of the monitored loss (NaN first: no previous loss).
    assert np.isnan(deltas[0])
    np.testing.assert_allclose(deltas[1:], np.diff(losses), rtol=1e-5, atol=1e-7)
    assert min(deltas[1:]) < 0  # here the loss falls in epoch 1: an absolute value would hide it
    changed = jax.tree_util.tree_map(lambda a, b: np.array_equal(a, np.asarray(b)), actor0, ts.algo.actor)
    assert not all(jax.tree_util.tree_leaves(changed))


def test_burn_in_cap_inside_the_jitted_epoch():
    # beta 0: the loss never settles, so only algo.burn_in_max_epochs opens the gate.
    cfg = residual_cfg("ddpg", **{"algo.burn_in": "true", "algo.burn_in_beta": 0.0, "algo.burn_in_max_epochs": 2})
    trainer = make_train(cfg, PointGoal(), TOY)
    ts = trainer.init(jax.random.key(0))
    flags = []
    for _ in range(3):
        ts, m = trainer.epoch(ts)
        flags.append((float(m["actor_on"]), int(m["actor_start_epoch"])))
    assert flags == [(0.0, -1), (0.0, 2), (1.0, 2)]


def test_warmup_scale_ramps_linearly_and_is_exactly_one_when_off():
    n = jnp.arange(0, 30)
    assert np.array_equal(np.asarray(warmup_scale(n, jnp.float32(0.0))), np.ones(30, np.float32))
    ramp = np.asarray(warmup_scale(n, jnp.float32(10.0)))
    np.testing.assert_allclose(ramp[:10], (np.arange(10) + 1) / 10.0, rtol=1e-6)
    assert np.all(ramp[10:] == 1.0)


def _actor_change_after_start(warmup):
    """Largest |change| of the actor's parameters over the first epoch after burn-in."""
    cfg = residual_cfg("ddpg", **{"algo.burn_in": "true", "algo.burn_in_beta": 1e9, "algo.actor_warmup": warmup})
    trainer = make_train(cfg, PointGoal(), TOY)
    ts = trainer.init(jax.random.key(0))
    for _ in range(2):
        ts, _ = trainer.epoch(ts)
    assert int(ts.burn_in.start_epoch) == 2 and int(ts.algo.step) == 20
    scale = float(actor_lr_ramp(trainer.setup, ts).actor_lr / ts.hp.actor_lr)
    before = jax.tree_util.tree_map(np.asarray, ts.algo.actor)
    ts, _ = trainer.epoch(ts)
    diffs = jax.tree_util.tree_map(lambda a, b: np.max(np.abs(a - np.asarray(b))), before, ts.algo.actor)
    return scale, max(jax.tree_util.tree_leaves(diffs))


def test_actor_warmup_ramps_the_actor_learning_rate_after_burn_in():
    scale_off, moved_off = _actor_change_after_start(0.0)
    scale_on, moved_on = _actor_change_after_start(1000.0)
    assert scale_off == 1.0
    np.testing.assert_allclose(scale_on, 1.0 / 1000.0, rtol=1e-6)  # the first actor update
    # 10 actor updates with rates (1..10) / 1000 of the full one: Adam's normalised steps
    # move the actor by ~0.55% of the unramped distance (allow up to 2%).
    assert moved_off > 0 and moved_on < 0.02 * moved_off


def test_controller_state_resets_at_episode_ends():
    stateful = Controller("count", lambda o, p, d, c, k: (jnp.zeros(2), c + 1), {}, stateful=True,
                          init_state_fn=lambda: jnp.zeros((), jnp.int32))
    cstate = init_cstate(stateful, 3) + 5
    out = reset_cstate(stateful, cstate, jnp.array([0.0, 1.0, 0.0]))
    np.testing.assert_array_equal(out, [5, 0, 5])
    assert init_cstate(None, 3) == ()
