"""``algo.accept_actor``: an epoch's actor update is kept only if its evaluation held up."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rpl_jax.acceptance import ACTOR_FIELDS, accept_step, init_accepted
from rpl_jax.testing.probe_envs import PointGoal
from rpl_jax.train import make_train
from rpl_jax.testing.tiny import tiny_cfg


def leaves_equal(a, b):
    return all(np.array_equal(np.asarray(x), np.asarray(y))
               for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)))


def cfg_for(**extra):
    return tiny_cfg("train.num_eval_envs=8", "algo.accept_actor=true", **extra)


@pytest.fixture(scope="module")
def trainer():
    return make_train(cfg_for(), PointGoal())


def test_accept_actor_needs_an_evaluation_every_epoch_and_a_unit_tolerance():
    with pytest.raises(ValueError, match=r"algo.accept_actor: true needs train.eval_every 1"):
        cfg_for(**{"train.eval_every": 2})
    with pytest.raises(ValueError, match=r"algo.accept_tol: must be in \[0, 1\], got 1.5"):
        cfg_for(**{"algo.accept_tol": 1.5})


def test_the_reference_is_the_frozen_policys_mean_and_does_not_walk_down(trainer):
    algo = trainer.init(jax.random.key(0)).algo
    moved = algo.replace(actor=jax.tree_util.tree_map(lambda x: x + 1.0, algo.actor), critic=())
    acc = init_accepted(algo)
    # Burn-in: the actor is frozen, so every evaluation is of the same policy.
    for s in (0.6, 0.8):
        acc, _, m = accept_step(acc, algo, jnp.float32(s), jnp.asarray(False), 0.1)
        assert float(m["actor_accepted"]) == 1.0
    np.testing.assert_allclose(float(acc.floor), 0.7, rtol=1e-6)
    # A trained epoch that fell more than the tolerance: the policy side goes back, the rest stays.
    rejected, out, m = accept_step(acc, moved, jnp.float32(0.55), jnp.asarray(True), 0.1)
    assert float(m["actor_accepted"]) == 0.0 and float(rejected.success) == pytest.approx(0.8)
    assert leaves_equal(out.actor, algo.actor) and out.critic == ()
    # Within the tolerance: kept.
    kept, out, m = accept_step(acc, moved, jnp.float32(0.65), jnp.asarray(True), 0.1)
    assert float(m["actor_accepted"]) == 1.0 and float(kept.success) == pytest.approx(0.65)
    assert leaves_equal(out.actor, moved.actor) and leaves_equal(kept.policy["actor"], moved.actor)
    assert set(kept.policy) == set(ACTOR_FIELDS)
    # The reference stays at the floor (0.7): 0.59 is rejected, though within 0.1 of the last
    # accepted evaluation (0.65).
    again, _, m = accept_step(kept, moved, jnp.float32(0.59), jnp.asarray(True), 0.1)
    assert float(m["actor_accepted"]) == 0.0 and float(m["accept_reference"]) == pytest.approx(0.7)


def test_without_burn_in_the_reference_is_the_last_accepted_evaluation(trainer):
    algo = trainer.init(jax.random.key(0)).algo
    acc = init_accepted(algo)
    acc, _, m = accept_step(acc, algo, jnp.float32(0.5), jnp.asarray(True), 0.1)  # nothing to compare with
    assert float(m["actor_accepted"]) == 1.0
    acc, _, m = accept_step(acc, algo, jnp.float32(0.45), jnp.asarray(True), 0.1)
    assert float(m["actor_accepted"]) == 1.0 and float(acc.success) == pytest.approx(0.45)
    _, _, m = accept_step(acc, algo, jnp.float32(0.3), jnp.asarray(True), 0.1)
    assert float(m["actor_accepted"]) == 0.0


def test_a_rejected_epoch_keeps_the_critic_and_restores_the_actor(trainer):
    ts = trainer.init(jax.random.key(1))
    ts, m = trainer.epoch(ts)  # no burn-in: the actor trains from epoch 0; the first is accepted
    assert float(m["actor_accepted"]) == 1.0
    before = jax.tree_util.tree_map(jnp.copy, ts.algo)
    # An estimate no evaluation can reach within the tolerance: the next update is rejected.
    ts = ts.replace(accepted=ts.accepted.replace(success=jnp.float32(2.0)))  # no burn-in: the last accepted
    ts, m = trainer.epoch(ts)
    assert float(m["actor_accepted"]) == 0.0
    for f in ("actor", "target_actor", "actor_opt"):
        assert leaves_equal(getattr(ts.algo, f), getattr(before, f)), f
    assert not leaves_equal(ts.algo.critic, before.critic)  # the critic kept learning
    assert int(ts.algo.step) > int(before.step)
