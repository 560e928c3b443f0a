"""VecEnv's auto-reset under the runs' vmap (rpl_jax.train vmaps its seeds with RUN_AXIS): the
reset stays a ``lax.cond`` taken over all runs, and the trajectories equal those of a plain
vmap, where the cond becomes a select that resets every env at every step."""

import jax
import jax.numpy as jnp
import numpy as np

from envs.env import RUN_AXIS, VecEnv, any_over_runs, vmap_runs
from rpl_jax import config, train
from rpl_jax.testing import probe_envs
from rpl_jax.testing.jaxprs import primitive_names

T, N, STEPS = 4, 3, 11


def _staggered_runs():
    """Two runs of N envs, the second one step ahead, so their episodes end at different steps."""
    venv = VecEnv(probe_envs.PointGoal(episode_length=T), N)
    a = venv.reset(jax.random.key(0))
    b = venv.step(venv.reset(jax.random.key(1)), jnp.full((N, 2), 0.3))
    return venv, jax.tree_util.tree_map(lambda x, y: jnp.stack([x, y]), a, b)


def _rollout(venv):
    def run(state):
        def body(s, i):
            s = venv.step(s, jnp.full((N, 2), 0.1) * jnp.cos(i))
            return s, (s.obs["observation"], s.reward, s.info["episode_end"], s.info["t"])
        return jax.lax.scan(body, state, jnp.arange(STEPS, dtype=jnp.float32))[1]
    return run


def test_named_runs_keep_the_reset_a_cond_and_match_the_select():
    venv, state = _staggered_runs()
    named = vmap_runs(_rollout(venv))
    plain = jax.vmap(_rollout(venv))
    assert "cond" in primitive_names(jax.make_jaxpr(named)(state))
    assert "cond" not in primitive_names(jax.make_jaxpr(plain)(state))  # batched predicate: a select
    got, want = jax.jit(named)(state), jax.jit(plain)(state)
    ends = np.asarray(got[2])
    # The runs' episodes end at different steps, and each env resets when its own episode ends.
    assert ends[0].any(axis=1).tolist() != ends[1].any(axis=1).tolist()
    for g, w in zip(got, want):
        np.testing.assert_allclose(np.asarray(g), np.asarray(w), rtol=1e-6, atol=0)
    np.testing.assert_array_equal(np.asarray(got[3]).max(), T - 1)


def test_any_over_runs_is_the_identity_outside_the_runs_vmap():
    assert bool(any_over_runs(jnp.bool_(True))) and not bool(any_over_runs(jnp.bool_(False)))
    both = jax.vmap(any_over_runs, axis_name=RUN_AXIS)(jnp.array([False, True]))
    np.testing.assert_array_equal(np.asarray(both), [True, True])


def test_the_trainers_seed_vmap_keeps_every_reset_a_cond():
    """``epoch`` binds the runs' axis: dropping it turns the epoch's auto-reset conds into
    selects (every env reset at every step), which the count of conds sees."""
    overrides = ["algo.hidden=8", "algo.depth=1", "algo.batch_size=8", "train.num_envs=3", "train.eval.envs=2",
                 "train.updates_per_cycle=1", "train.buffer_size=60", "train.cycles_per_epoch=1"]
    trainer = train.make_train(config.load(None, overrides, check_env=False), probe_envs.PointGoal(episode_length=T))
    ts = trainer.init([0, 1])
    setup = trainer.setup
    unnamed = lambda s: jax.vmap(lambda r: train.train_epoch(setup, r, s.epoch[0]))(s)  # noqa: E731
    conds = lambda fn: primitive_names(jax.make_jaxpr(fn)(ts)).count("cond")  # noqa: E731
    assert conds(trainer.epoch) > conds(unnamed)
    assert conds(trainer.epoch) == conds(lambda s: vmap_runs(lambda r: train.train_epoch(setup, r, s.epoch[0]))(s))
