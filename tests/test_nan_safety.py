"""NaN safety: diverged envs are reset, counted and kept out of the buffer; non-finite
losses skip the update."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rpl_jax import critic_gate, config, train
from rpl_jax.testing import reference
from rpl_jax.testing.probe_envs import DivergingPoint
from rpl_jax.testing.reference import one_run

N, BAD, STEP = 8, (1, 3), 6  # T = 10: each bad env diverges once per rollout, at its 6th step
SMALL = ["algo.hidden=16", "algo.depth=1", "algo.batch_size=32", "algo.target_update=step", f"train.num_envs={N}",
         "train.eval.envs=4", "train.cycles_per_epoch=2", "train.updates_per_cycle=3", "train.buffer_size=400"]


def collected(nan_envs, nan_step=STEP, sets=()):
    cfg = config.load(None, SMALL + list(sets), check_env=False)
    setup = train.make_setup(cfg, DivergingPoint(nan_envs, nan_step))
    ts = jax.jit(lambda k: train.init_train_state(setup, k, config.hparams(cfg, 2)))(jax.random.key(0))
    ts, metrics = jax.jit(lambda s, k: reference.collect(setup, s, k))(ts, jax.random.key(1))
    return setup, ts, jax.device_get(metrics)


@pytest.fixture(scope="module")
def clean():
    return collected(())


@pytest.fixture(scope="module")
def faulty():
    return collected(BAD)


def test_diverged_envs_are_reset_counted_and_not_stored(clean, faulty):
    _, ts, metrics = faulty
    assert int(metrics["nan_resets"]) == len(BAD)
    assert int(clean[2]["nan_resets"]) == 0
    data = jax.device_get(ts.buffer.data)
    assert all(np.all(np.isfinite(x)) for x in jax.tree_util.tree_leaves(data))
    assert all(np.all(np.isfinite(x)) for x in jax.tree_util.tree_leaves(jax.device_get(ts.norm)))
    length = np.asarray(ts.buffer.length)[:N]
    np.testing.assert_array_equal(length, [STEP - 1 if i in BAD else 10 for i in range(N)])
    good = [i for i in range(N) if i not in BAD]
    clean_data = jax.device_get(clean[1].buffer.data)
    for a, b in zip(jax.tree_util.tree_leaves(data), jax.tree_util.tree_leaves(clean_data)):
        np.testing.assert_array_equal(a[good], b[good])  # the other envs are unaffected
        np.testing.assert_array_equal(a[list(BAD), : STEP - 1], b[list(BAD), : STEP - 1])  # steps before it too


def test_episode_diverging_at_its_first_step_is_dropped():
    _, ts, metrics = collected(BAD, nan_step=1)
    assert int(metrics["nan_resets"]) == 10 * len(BAD)  # every reset episode diverges at once again
    assert int(ts.buffer.size) == N - len(BAD) and int(ts.buffer.pos) == N - len(BAD)
    assert np.all(np.asarray(ts.buffer.length)[: N - len(BAD)] == 10)


def poisoned(ts):
    """``ts`` with every stored observation NaN: every update's losses are non-finite."""
    obs = ts.buffer.data["obs"]
    return ts.replace(buffer=ts.buffer.replace(data=dict(ts.buffer.data, obs=dict(
        obs, observation=jnp.full_like(obs["observation"], jnp.nan)))))


def test_non_finite_loss_skips_the_update(faulty):
    setup, ts, _ = faulty
    step = jax.jit(lambda s, k: train.update(setup, s, k))
    algo, m = step(ts, jax.random.key(2))
    assert float(m["skipped_updates"]) == 0
    moved = [not np.array_equal(a, b) for a, b in zip(jax.tree_util.tree_leaves(algo.critic),
                                                      jax.tree_util.tree_leaves(ts.algo.critic))]
    assert all(moved)
    algo, m = step(poisoned(ts), jax.random.key(2))
    assert float(m["skipped_updates"]) == 1 and not np.isfinite(float(m["critic_loss"]))
    for a, b in zip(jax.tree_util.tree_leaves(algo), jax.tree_util.tree_leaves(ts.algo)):
        np.testing.assert_array_equal(a, b)  # params, targets, optimiser states, step counter


def test_epoch_metrics_count_resets_and_skips():
    cfg = config.load(None, SMALL, check_env=False)
    trainer = one_run(train.make_train(cfg, DivergingPoint(BAD, STEP)))
    ts, m = trainer.epoch(trainer.init(jax.random.key(0)))
    m = jax.device_get(m)
    assert float(m["nan_resets"]) == len(BAD) * cfg.train.cycles_per_epoch
    assert float(m["skipped_updates"]) == 0
    assert all(np.isfinite(float(v)) for v in m.values())
    assert all(np.all(np.isfinite(x)) for x in jax.tree_util.tree_leaves(jax.device_get(ts.algo)))


def test_a_cycle_that_skips_every_update_has_nan_losses_and_an_epoch_of_them_keeps_the_gate_shut():
    """A skipped update's metrics are left out of the means: a cycle with none applied reports
    NaN (not 0), the epoch averages the cycles that applied one, and the critic gate stays shut
    on an epoch whose evaluation gave no finite gap."""
    setup, ts, _ = collected(BAD, sets=[])
    learn = jax.jit(lambda s, k: train.learn(setup, s, k)[1])
    dead, live = jax.device_get(learn(poisoned(ts), jax.random.key(3))), jax.device_get(learn(ts, jax.random.key(3)))
    U = setup.loop.updates_per_cycle
    assert float(dead["skipped_updates"]) == U and float(live["skipped_updates"]) == 0
    losses = [k for k in dead if k != "skipped_updates"]
    assert "critic_loss" in losses and all(np.isnan(dead[k]) for k in losses)
    assert all(np.isfinite(live[k]) for k in losses)

    collect = {"train_success": 0.5, "train_return": -3.0, "nan_resets": 1.0}

    def cycles(*outs):  # a 2-cycle epoch's train_out, leaves [C]
        return {k: jnp.asarray([float({**o, **collect}[k]) for o in outs], jnp.float32) for k in {**dead, **collect}}

    eval_out = {"success": jnp.zeros((1, 4)), "return": jnp.zeros((1, 4)), "critic_value": jnp.full((1, 4), jnp.nan),
                "seen_value": jnp.zeros((1, 4)), "abs_seen_value": jnp.zeros((1, 4))}
    before = ts.replace(gate=critic_gate.init_gate(True, ts.algo))  # a residual run's frozen actor
    assert not bool(before.gate.actor_on)
    close = jax.jit(lambda s, out: train.close_epoch(setup, s, out, eval_out))
    _, m = jax.device_get(close(before, cycles(dead, live)))
    for k in losses:
        np.testing.assert_allclose(m[k], live[k], rtol=1e-6)  # the live cycle's, not its mean with 0
    assert float(m["skipped_updates"]) == U and float(m["nan_resets"]) == 2 and float(m["train_success"]) == 0.5
    after, m = jax.device_get(close(before, cycles(dead, dead)))
    assert all(np.isnan(m[k]) for k in losses)
    assert not bool(after.gate.actor_on)


def test_updates_skip_while_the_replay_holds_no_episode():
    """Every env diverging at its first step stores nothing; a draw from the empty ring would be
    zeros rewarded as successes (finite losses), so the updates must skip, not learn from them."""
    setup, ts, metrics = collected(tuple(range(N)), nan_step=1)
    assert int(ts.buffer.size) == 0 and int(metrics["nan_resets"]) > 0
    algo, m = jax.jit(lambda s, k: train.update(setup, s, k))(ts, jax.random.key(2))
    assert float(m["skipped_updates"]) == 1
    for a, b in zip(jax.tree_util.tree_leaves(algo), jax.tree_util.tree_leaves(ts.algo)):
        np.testing.assert_array_equal(a, b)
