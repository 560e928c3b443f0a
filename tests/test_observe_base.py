"""``algo.observe_base``: the actor and critic see the controller's drawn action; replay keeps it."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from rpl_jax import config, export
from rpl_jax.rollout import rollout
from rpl_jax.residual import next_base
from rpl_jax.testing import reference
from rpl_jax.testing import stateful_probe
from rpl_jax.testing.probe_envs import PointGoal
from rpl_jax.testing.reference import one_run
from rpl_jax.testing.tiny import actor_on, tiny_cfg, unguarded
from rpl_jax.train import init_train_state, make_policy, make_setup, make_train, policy_input, to_batch


STICKY, COUNT = stateful_probe.sticky_point(), stateful_probe.count_point()


@pytest.fixture(scope="module", autouse=True)
def probe_task():
    # load_policy rebuilds the env and controller by name.
    envs.register("PointGoal", "rpl_jax.testing.probe_envs:PointGoal",
                  {"sticky_point": "rpl_jax.testing.stateful_probe:sticky_point",
                   "count_point": "rpl_jax.testing.stateful_probe:count_point"})


def cfg_for(observe=True, **extra):
    return tiny_cfg("algo.name=ddpg", "algo.batch_size=64", "algo.residual=true", "env.controller=sticky_point",
                    "train.num_envs=8", "train.num_eval_envs=8", "train.buffer_size=800",
                    **{"algo.observe_base": observe, **extra})


def test_observe_base_needs_a_residual_and_no_joint_training():
    with pytest.raises(ValueError, match=r"algo.observe_base: true needs algo.residual: true"):
        config.load(None, ["algo.observe_base=true"], check_env=False)
    with pytest.raises(ValueError, match=r"algo.observe_base: not supported together with algo.train_controller"):
        cfg_for(**{"algo.train_controller": "true"})


def test_input_grows_by_the_action_and_the_initial_policy_is_the_controller():
    off, on = make_setup(cfg_for(False), PointGoal(), STICKY), make_setup(cfg_for(True), PointGoal(), STICKY)
    assert on.x_dim == off.x_dim + 2
    ts = init_train_state(on, jax.random.key(0), config.hparams(cfg_for(True), 2))
    venv_obs = on.venv.reset(jax.random.key(1)).obs
    cstate = {"prev": jax.random.uniform(jax.random.key(2), (8, 2), minval=-1, maxval=1), "has_prev": jnp.ones((8,))}
    action, record, new_cstate = make_policy(on, ts, True)(venv_obs, cstate, jax.random.key(3))
    # Zero-initialised last layer: the action is the controller's draw, bit for bit.
    np.testing.assert_array_equal(np.asarray(action), np.asarray(record["base"]))
    np.testing.assert_array_equal(np.asarray(record["next_cstate"]["prev"]), np.asarray(new_cstate["prev"]))
    assert np.all(np.asarray(record["action"]) == 0.0)
    with pytest.raises(ValueError, match="needs the controller's actions"):
        policy_input(on, ts.norm, ts.hp, venv_obs)


@pytest.fixture(scope="module")
def explored():
    """An exploring rollout of the observe_base policy over STICKY (with a non-zero actor)."""
    cfg = cfg_for(True)
    setup = make_setup(cfg, PointGoal(), STICKY)
    ts = init_train_state(setup, jax.random.key(0), config.hparams(cfg, 2))
    last = ts.algo.actor["params"]["MLP_0"]["Dense_2"]
    actor = jax.tree_util.tree_map(lambda x: x, ts.algo.actor)
    actor["params"]["MLP_0"]["Dense_2"] = {"kernel": last["kernel"] + 0.3, "bias": last["bias"]}
    ts = ts.replace(algo=ts.algo.replace(actor=actor))
    traj = jax.jit(lambda k: rollout(setup.venv, make_policy(setup, ts, False), STICKY, k, True))(jax.random.key(4))
    return setup, ts, traj


def test_the_stored_base_is_the_draw_that_acted(explored):
    setup, _, traj = explored
    step = traj["step"]
    base, residual, cstate = step["base"], step["action"], step["next_cstate"]
    # The state after each step holds the action the controller drew at it ...
    np.testing.assert_array_equal(np.asarray(cstate["prev"]), np.asarray(base))
    # ... and the next step's draw is either a repeat of it or a fresh P step, about half each.
    repeated = np.all(np.asarray(base[:, 1:]) == np.asarray(base[:, :-1]), axis=-1)
    assert 0.3 < repeated.mean() < 0.7
    # The fixture's actor is not zero, so the stored residual is the actor's, not all zeros.
    assert np.any(np.asarray(residual) != 0.0)


def test_replay_next_base_continues_from_the_stored_state():
    # A deterministic stateful controller: from the stored state, the next step's base is
    # exactly the one the rollout drew at the next step (same goal, no relabelling).
    cfg = cfg_for(True, **{"env.controller": "count_point"})
    setup = make_setup(cfg, PointGoal(), COUNT)
    ts = init_train_state(setup, jax.random.key(0), config.hparams(cfg, 2))
    traj = jax.jit(lambda k: rollout(setup.venv, make_policy(setup, ts, False), COUNT, k, True))(jax.random.key(5))
    step = traj["step"]
    n, t = step["base"].shape[:2]
    flat = jax.tree_util.tree_map(lambda x: jnp.reshape(x[:, :-1], (n * (t - 1),) + x.shape[2:]), step)
    next_obs = dict(flat["next_obs"], desired_goal=flat["obs"]["desired_goal"])
    got = next_base(COUNT, next_obs, flat["next_cstate"], jax.random.key(6))
    want = jnp.reshape(step["base"][:, 1:], (n * (t - 1), 2))
    np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=0, atol=1e-6)
    # The batch's inputs end with the stored base and with that next base.
    batch = to_batch(setup, ts, flat, jax.random.key(6))
    np.testing.assert_array_equal(np.asarray(batch.x[:, -2:]), np.asarray(flat["base"]))
    np.testing.assert_allclose(np.asarray(batch.next_x[:, -2:]), np.asarray(want), rtol=0, atol=1e-6)
    assert batch.base is None  # the critic sees the base through x; no clip unless effective_residual


def test_exported_policy_feeds_the_controller_action_to_the_actor(tmp_path):
    cfg = cfg_for(True, **{"env.name": "PointGoal", "env.controller": "count_point",
                           "algo.actor_lr": "0.01"})
    with unguarded():  # the actor trains in epoch 0 and is kept
        trainer = one_run(make_train(cfg, PointGoal(), COUNT))
        ts, _ = trainer.epoch(actor_on(trainer.init(jax.random.key(0))))
    export.save_policy(str(tmp_path), cfg, ts.algo.actor, ts.norm, seed=0, epoch=1)
    _, policy_fn, cstate0 = export.load_policy(str(tmp_path))
    setup = trainer.setup
    obs = reference.eval_venv(setup).reset(jax.random.key(5)).obs
    cstate = {"t": jnp.full((8,), 3.0)}  # a later step: the base depends on the state
    want, record, _ = make_policy(setup, ts, True)(obs, cstate, jax.random.key(0))
    assert np.any(np.asarray(record["action"]) != 0.0)  # the actor moved, so its input matters
    got = jax.vmap(lambda o, c: policy_fn(o, c, jax.random.key(0))[0])(obs, cstate)
    np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=1e-6, atol=1e-7)
    assert float(cstate0["t"]) == 0.0


@pytest.mark.parametrize("effective", [False, True])
def test_training_with_the_observed_base_runs(effective):
    cfg = cfg_for(True, **{"algo.effective_residual": str(effective).lower()})
    trainer = one_run(make_train(cfg, PointGoal(), STICKY))
    ts, m = trainer.epoch(trainer.init(jax.random.key(0)))
    assert np.isfinite(float(m["critic_loss"])) and np.isfinite(float(m["actor_loss"]))
    assert float(m["skipped_updates"]) == 0.0
    assert set(ts.buffer.data) >= {"base", "next_cstate"}
