import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.controller import Controller
from rpl_jax import config
from rpl_jax import critic_gate
from rpl_jax.algos.common import AlgoState
from rpl_jax.rollout import rollout
from rpl_jax.normalizer import update_stats
from rpl_jax.residual import init_cstate, reset_cstate
from rpl_jax.testing.probe_envs import PointGoal
from rpl_jax.testing.reference import one_run
from rpl_jax.testing.tiny import tiny_cfg
from rpl_jax.train import critic_values, init_train_state, make_policy, make_setup, make_train, policy_input


def toy_fn(obs, params, differentiable):
    return jnp.clip(params["gain"] * (obs["desired_goal"] - obs["observation"]), -1.0, 1.0)


TOY = Controller("toy", toy_fn, {"gain": jnp.float32(3.7)})


def residual_cfg(algo, **extra):
    return tiny_cfg(f"algo.name={algo}", "algo.residual=true", "env.controller=toy", **extra)


@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac"])
def test_residual_policy_is_the_controller_at_init(algo):
    env = PointGoal()
    cfg = residual_cfg(algo)
    setup = make_setup(cfg, env, TOY)
    ts = init_train_state(setup, jax.random.key(0), config.hparams(cfg, env.action_size))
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


def test_episode_values_bootstrap_the_tail_from_the_critic():
    gamma = jnp.float32(0.9)  # a horizon of 10 steps: these episodes read their first step only
    reward = jnp.array([[-1.0, -1.0, 0.0, 0.0], [-1.0, -1.0, -1.0, -1.0]])
    valid = jnp.array([[1.0, 1.0, 1.0, 1.0], [1.0, 1.0, 0.0, 0.0]])  # row 1 ends after 2 steps
    q = jnp.array([[-2.0, 9.0, 9.0, -0.5], [-3.0, -4.0, 9.0, 9.0]])
    out = critic_gate.episode_values(q, reward, valid, gamma)
    # row 0: r0 + g r1 + g^2 r2 + g^3 Q(s3); row 1 (2 valid steps): r0 + g Q(s1).
    np.testing.assert_allclose(out["seen_value"], [-1 - 0.9 + 0.0 + 0.729 * -0.5, -1 + 0.9 * -4.0], rtol=1e-6)
    np.testing.assert_allclose(out["critic_value"], [-2.0, -3.0])
    np.testing.assert_allclose(out["abs_seen_value"], np.abs(out["seen_value"]))
    none = critic_gate.episode_values(q[:1], reward[:1], jnp.zeros((1, 4)), gamma)
    assert float(none["seen_value"][0]) == 0.0 and float(none["critic_value"][0]) == 0.0


def test_episode_values_read_every_step_a_horizon_before_the_end():
    # gamma 0.5: a horizon of 2 steps. Of 6 valid steps, t <= 6 - 1 - 2 = 3 are read; of 3
    # valid steps, only the first.
    gamma = jnp.float32(0.5)
    reward = jnp.arange(1.0, 7.0)[None].repeat(2, axis=0)
    valid = jnp.array([[1.0] * 6, [1.0] * 3 + [0.0] * 3])
    q = jnp.arange(10.0, 16.0)[None].repeat(2, axis=0)
    np.testing.assert_array_equal(critic_gate.read_steps(valid, gamma),
                                  [[1, 1, 1, 1, 0, 0], [1, 0, 0, 0, 0, 0]])
    seen = critic_gate.returns_to_go(q, reward, valid, gamma)

    def to_go(t, length):  # the definition, summed term by term
        return sum(gamma ** (k - t) * reward[0, k] for k in range(t, length - 1)) + gamma ** (length - 1 - t) * q[0, length - 1]

    np.testing.assert_allclose(seen[0], [to_go(t, 6) for t in range(6)], rtol=1e-6)
    np.testing.assert_allclose(seen[1], [to_go(t, 3) for t in range(3)] + [0.0] * 3, rtol=1e-6)
    out = critic_gate.episode_values(q, reward, valid, gamma)
    np.testing.assert_allclose(out["critic_value"], [np.mean([10, 11, 12, 13]), 10.0], rtol=1e-6)
    np.testing.assert_allclose(out["seen_value"], [np.mean([to_go(t, 6) for t in range(4)]), to_go(0, 3)], rtol=1e-6)


def _gap_metrics(predicted, seen):
    return {"eval_critic_value": jnp.float32(predicted), "eval_seen_value": jnp.float32(seen),
            "eval_abs_seen_value": jnp.float32(abs(seen))}


def test_gate_opens_once_the_critic_predicts_the_return_and_never_closes():
    algo = _algo_state(0.0)
    gate = critic_gate.init_gate(True, algo)
    assert not bool(gate.actor_on) and bool(critic_gate.init_gate(False, algo).actor_on)
    for epoch, (pred, seen) in enumerate([(0.0, -10.0), (-5.0, -10.0), (-9.0, -10.0)]):
        gap = critic_gate.gap(_gap_metrics(pred, seen))
        gate, algo, m = critic_gate.gate_step(gate, algo, gap, jnp.float32(0.9), jnp.float32(-5.0), jnp.int32(epoch))
        assert float(m["actor_kept"]) == 1.0  # a frozen actor is nothing to judge
    # gaps 1.0, 0.5, 0.1: the third is below GAP, so the actor trains from epoch 3.
    assert bool(gate.actor_on) and int(gate.start_epoch) == 3
    np.testing.assert_allclose(float(gate.gap), 0.1, rtol=1e-6)
    nan = critic_gate.gap(_gap_metrics(jnp.nan, -10.0))
    shut = critic_gate.init_gate(True, algo)
    assert not bool(critic_gate.gate_step(shut, algo, nan, jnp.float32(jnp.nan), jnp.float32(jnp.nan),
                                          jnp.int32(0))[0].actor_on)


def _algo_state(value):
    return AlgoState(actor={"w": jnp.full((2,), value)}, critic={"w": jnp.zeros(2)}, target_actor={"w": jnp.full((2,), value)},
                     target_critic={"w": jnp.zeros(2)}, actor_opt={"m": jnp.full((2,), value)}, critic_opt=(),
                     log_alpha=(), alpha_opt=(), step=jnp.int32(0))


def _step(gate, algo, success, ret, guarded=True):
    return critic_gate.gate_step(gate, algo, jnp.float32(0.1), jnp.float32(success), jnp.float32(ret), jnp.int32(5),
                                 guarded=guarded)


def test_the_reference_is_the_frozen_mean_then_the_best_kept_evaluation():
    algo = _algo_state(1.0)
    gate = critic_gate.init_gate(True, algo).replace(frozen_evals=jnp.int32(0))
    for success, ret in ((0.40, -30.0), (0.50, -20.0)):  # two frozen evaluations of the controller
        gate = gate.replace(actor_on=jnp.asarray(False))
        gate, algo, _ = _step(gate, algo, success, ret)
    assert float(gate.ref_success) == pytest.approx(0.45) and float(gate.ref_return) == pytest.approx(-25.0)
    assert int(gate.frozen_evals) == 2
    gate = gate.replace(actor_on=jnp.asarray(True))
    gate, algo, m = _step(gate, algo, 0.60, -24.0)  # better success, return within 5 %: kept, raises both
    assert float(m["actor_kept"]) == 1.0
    assert float(gate.ref_success) == pytest.approx(0.60) and float(gate.ref_return) == pytest.approx(-24.0)
    gate, algo, m = _step(gate, algo, 0.57, -25.0)  # within both tolerances: kept, the reference stays
    assert float(m["actor_kept"]) == 1.0 and float(gate.ref_success) == pytest.approx(0.60)
    assert float(gate.ref_return) == pytest.approx(-24.0) and float(m["kept_eval_success"]) == pytest.approx(0.57)


def test_guard_restores_the_kept_actor_after_a_worse_evaluation():
    kept = _algo_state(1.0)
    gate = critic_gate.init_gate(False, kept).replace(kept_success=jnp.float32(0.9), ref_success=jnp.float32(0.9),
                                                      ref_return=jnp.float32(-10.0))  # training, kept = 1.0
    moved = _algo_state(7.0).replace(critic={"w": jnp.ones(2)})
    # Success 0.1 against 0.9, or a return 20 % below the reference: the epoch goes back.
    for success, ret in ((0.1, -10.0), (0.9, -12.0)):
        gate2, algo, m = _step(gate, moved, success, ret)
        assert float(m["actor_kept"]) == 0.0 and float(m["kept_eval_success"]) == pytest.approx(0.9)
        for field, leaf in (("actor", "w"), ("target_actor", "w"), ("actor_opt", "m")):
            np.testing.assert_array_equal(getattr(algo, field)[leaf], [1.0, 1.0])
        np.testing.assert_array_equal(algo.critic["w"], [1.0, 1.0])  # the critic keeps what it learned
        assert float(gate2.ref_success) == pytest.approx(0.9) and float(gate2.ref_return) == pytest.approx(-10.0)
    # Within the tolerances (0.05 success, 5 % return) the epoch is kept and is the new kept side.
    for success, ret in ((0.86, -10.4), (0.95, -9.0)):
        gate3, algo, m = _step(gate, moved, success, ret)
        assert float(m["actor_kept"]) == 1.0 and float(m["kept_eval_success"]) == pytest.approx(success)
        np.testing.assert_array_equal(algo.actor["w"], [7.0, 7.0])
        np.testing.assert_array_equal(gate3.kept["actor"]["w"], [7.0, 7.0])
    # From scratch (guarded False) every epoch is kept, whatever its evaluation.
    _, algo, m = _step(gate, moved, 0.0, -50.0, guarded=False)
    assert float(m["actor_kept"]) == 1.0 and float(algo.actor["w"][0]) == 7.0


def test_gate_freezes_the_actor_inside_the_jitted_epoch(monkeypatch):
    for name in ("GAP", "SUCCESS_DROP", "RETURN_DROP"):  # any finite gap opens, every epoch is kept
        monkeypatch.setattr(critic_gate, name, float("inf"))
    trainer = one_run(make_train(residual_cfg("ddpg"), PointGoal(), TOY))
    ts = trainer.init(jax.random.key(0))
    actor0 = jax.tree_util.tree_map(np.asarray, ts.algo.actor)
    critic0 = jax.tree_util.tree_map(np.asarray, ts.algo.critic)
    ts, m = trainer.epoch(ts)
    assert (float(m["actor_on"]), int(m["actor_start_epoch"])) == (0.0, 1)
    assert np.isfinite(float(m["critic_gap"]))
    same = jax.tree_util.tree_map(lambda a, b: np.array_equal(a, np.asarray(b)), actor0, ts.algo.actor)
    assert all(jax.tree_util.tree_leaves(same))  # frozen in epoch 0, the critic has moved
    moved = jax.tree_util.tree_map(lambda a, b: np.array_equal(a, np.asarray(b)), critic0, ts.algo.critic)
    assert not all(jax.tree_util.tree_leaves(moved))
    ts, m = trainer.epoch(ts)
    assert float(m["actor_on"]) == 1.0 and float(m["actor_kept"]) == 1.0
    changed = jax.tree_util.tree_map(lambda a, b: np.array_equal(a, np.asarray(b)), actor0, ts.algo.actor)
    assert not all(jax.tree_util.tree_leaves(changed))


def test_critic_values_match_the_critic_on_the_evaluation_episodes():
    cfg = residual_cfg("ddpg")
    setup = make_setup(cfg, PointGoal(), TOY)
    ts = init_train_state(setup, jax.random.key(0), config.hparams(cfg, 2))
    traj = rollout(setup.venv, make_policy(setup, ts, True), TOY, jax.random.key(1), True)
    values = critic_values(setup, ts, traj)
    obs0 = jax.tree_util.tree_map(lambda x: x[:, 0], traj["step"]["obs"])
    q0 = setup.algo.q(ts.algo, policy_input(setup, ts.norm, ts.hp, obs0), traj["step"]["action"][:, 0])[0]
    np.testing.assert_allclose(values["critic_value"], q0, rtol=1e-6)
    T = traj["valid"].shape[1]
    last = jax.tree_util.tree_map(lambda x: x[:, T - 1], traj["step"]["obs"])
    qT = setup.algo.q(ts.algo, policy_input(setup, ts.norm, ts.hp, last), traj["step"]["action"][:, T - 1])[0]
    disc = ts.hp.gamma ** jnp.arange(T - 1)
    expected = jnp.sum(traj["step"]["reward"][:, :T - 1] * disc, axis=1) + ts.hp.gamma ** (T - 1) * qT
    np.testing.assert_allclose(values["seen_value"], expected, rtol=1e-5)
    # At a short horizon the gate reads later steps too: the critic at each of them.
    short = ts.replace(hp=ts.hp.replace(gamma=jnp.float32(0.5)))
    q_steps = jnp.stack([setup.algo.q(ts.algo, policy_input(setup, ts.norm, ts.hp, jax.tree_util.tree_map(
        lambda x: x[:, t], traj["step"]["obs"])), traj["step"]["action"][:, t]).min(axis=0) for t in range(T)], axis=1)
    want = critic_gate.episode_values(q_steps, traj["step"]["reward"], traj["valid"], jnp.float32(0.5))
    got = critic_values(setup, short, traj)
    assert float(jnp.sum(critic_gate.read_steps(traj["valid"], jnp.float32(0.5)))) > traj["valid"].shape[0]
    for k in want:
        np.testing.assert_allclose(got[k], want[k], rtol=1e-5)


def test_controller_state_resets_at_episode_ends():
    stateful = Controller("count", lambda o, p, d, c, k: (jnp.zeros(2), c + 1), {}, stateful=True,
                          init_state_fn=lambda: jnp.zeros((), jnp.int32))
    cstate = init_cstate(stateful, 3) + 5
    out = reset_cstate(stateful, cstate, jnp.array([0.0, 1.0, 0.0]))
    np.testing.assert_array_equal(out, [5, 0, 5])
    assert init_cstate(None, 3) == ()


def test_td_targets_are_clipped_to_the_value_range_of_the_task_rewards():
    from rpl_jax.train import value_range

    class Bounded(PointGoal):
        reward_bounds = (-1.0, 0.0)

    cfg = residual_cfg("ddpg")
    hp = config.hparams(cfg, 2)
    bounded = value_range(make_setup(cfg, Bounded(), TOY), hp)
    np.testing.assert_allclose(float(bounded.target_min), -1.0 / (1.0 - float(hp.gamma)), rtol=1e-6)
    assert float(bounded.target_max) == 0.0
    assert value_range(make_setup(cfg, PointGoal(), TOY), hp) is hp  # an unbounded task: no clip
    assert (float(hp.target_min), float(hp.target_max)) == (-np.inf, np.inf)
