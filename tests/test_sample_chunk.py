"""A cycle's update batches drawn a chunk at a time (``train.updates``) are the batches that
one-by-one draws give, bit for bit, for goal (HER) and plain tasks, on one ring and on a
sharded replay; the learner states after the cycle agree (bit for bit on one ring here; on the
sharded replay XLA compiled the update's arithmetic differently and rounded 1 ulp apart)."""

import jax
import numpy as np
import pytest

from rpl_jax import config, train
from rpl_jax.buffer import tree_nbytes
from rpl_jax.testing import reference
from rpl_jax.testing.probe_envs import ObsReward, PointGoal
from rpl_jax.testing.stateful_probe import sticky_point

SMALL = ["algo.hidden=16", "algo.depth=1", "algo.batch_size=32", "train.num_envs=8", "train.eval.envs=4",
         "train.cycles_per_epoch=1", "train.updates_per_cycle=6", "train.buffer_size=400"]


def one_by_one(setup, ts, key):
    """The cycle's updates as they were before chunks: each draws its own batch."""
    def body(algo, k):
        return train.update(setup, ts.replace(algo=algo), k)

    return jax.lax.scan(body, ts.algo, jax.random.split(key, setup.loop.updates_per_cycle))


def filled(env, sets, controller=None):
    cfg = config.load(None, SMALL + sets, check_env=False)
    setup = train.make_setup(cfg, env, controller)
    ts = jax.jit(lambda k: train.init_train_state(setup, k, config.hparams(cfg, 2)))(jax.random.key(0))
    ts, _ = jax.jit(lambda s, k: reference.collect(setup, s, k))(ts, jax.random.key(1))
    return setup, ts.replace(gate=ts.gate.replace(actor_on=jax.numpy.asarray(True)))


@pytest.mark.parametrize("env, sets, controller", [
    (PointGoal(), ["algo.target_update=step"], None),
    (PointGoal(), ["train.replay_shards=2"], None),
    (ObsReward(), ["train.her.strategy=none"], None),
    # A residual over a stateful, random controller.
    (PointGoal(), ["algo.residual=true", "env.controller=sticky_point"], sticky_point()),
], ids=["her", "her-sharded", "plain", "residual-stateful"])
def test_chunked_draws_give_the_one_by_one_updates(env, sets, controller, monkeypatch):
    # 3 updates' batches per chunk: two chunks in the cycle of 6.
    cfg = config.load(None, SMALL + sets, check_env=False)
    per_update = 32 * tree_nbytes(train.example_step(train.make_setup(cfg, env, controller)))
    monkeypatch.setattr(train, "SAMPLE_CHUNK_BYTES", 3 * per_update + 1)
    setup, ts = filled(env, sets, controller)
    assert train.sample_chunk(setup) == 3
    key = jax.random.key(2)
    algo, metrics = jax.jit(lambda s, k: train.updates(setup, s, k))(ts, key)
    ref_algo, ref_metrics = jax.jit(lambda s, k: one_by_one(setup, s, k))(ts, key)
    assert int(algo.step) == 6
    for a, b in zip(jax.tree_util.tree_leaves(algo), jax.tree_util.tree_leaves(ref_algo)):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-9)
    for k in ref_metrics:
        assert metrics[k].shape == (6,)
        np.testing.assert_allclose(metrics[k], ref_metrics[k], rtol=1e-6, atol=1e-9)
    # The draws themselves: the vmapped chunk against one draw per batch key, exactly.
    ks = jax.vmap(lambda k: train.update_keys(k)[0])(jax.random.split(key, 3))
    chunk = jax.jit(lambda s: jax.vmap(lambda k: train.sample_transitions(setup, s, k))(ks))(ts)
    draw = jax.jit(lambda s, k: train.sample_transitions(setup, s, k))
    for i in range(3):
        for a, b in zip(jax.tree_util.tree_leaves(chunk), jax.tree_util.tree_leaves(draw(ts, ks[i]))):
            np.testing.assert_array_equal(a[i], b)
    moved = [not np.array_equal(a, b) for a, b in zip(jax.tree_util.tree_leaves(algo.actor),
                                                      jax.tree_util.tree_leaves(ts.algo.actor))]
    assert all(moved)  # the actor learned, so the comparison covers both losses


@pytest.mark.parametrize("updates, budget_updates, chunk", [(2000, 63, 50), (2000, 250, 250), (40, 10_000, 40),
                                                            (7, 3, 1), (6, 0, 1)])
def test_sample_chunk_is_the_largest_divisor_that_fits(updates, budget_updates, chunk, monkeypatch):
    setup = train.make_setup(config.load(None, SMALL + [f"train.updates_per_cycle={updates}"], check_env=False),
                             PointGoal())
    per_update = 32 * tree_nbytes(train.example_step(setup))
    monkeypatch.setattr(train, "SAMPLE_CHUNK_BYTES", budget_updates * per_update)
    assert train.sample_chunk(setup) == chunk
