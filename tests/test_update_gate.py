"""The learners' actor gate is a select: no conditional (a host round trip per update on a GPU)
inside the update of an unbatched run, and the gated step moves exactly when it is on."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rpl_jax import config, critic_gate
from rpl_jax.algos.common import adam_step, gated_adam_step, ADAM
from rpl_jax.testing import probe_envs
from rpl_jax.testing.jaxprs import primitive_names
from rpl_jax.testing.reference import collect
from rpl_jax.testing.reference import one_run
from rpl_jax.train import make_train, update


@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac"])
def test_one_update_of_an_unbatched_run_has_no_conditional(algo):
    overrides = [f"algo.name={algo}", "algo.hidden=16", "algo.depth=1", "algo.batch_size=8", "train.num_envs=4",
                 "train.eval.envs=2", "train.buffer_size=200", "train.her.strategy=none"]
    if algo == "sac":
        overrides.append("algo.sac.learn_alpha=true")  # its temperature step is gated too
    trainer = one_run(make_train(config.load(None, overrides, check_env=False), probe_envs.ConstantReward()))
    ts = trainer.init(jax.random.key(0))
    found = set(primitive_names(jax.make_jaxpr(lambda s, k: update(trainer.setup, s, k))(ts, jax.random.key(1))))
    assert "dot_general" in found  # the walk sees the networks
    assert not found & {"cond", "while"}, sorted(found & {"cond", "while"})


def test_the_gated_step_is_adam_when_on_and_the_identity_when_off():
    params = {"w": jnp.arange(6.0).reshape(2, 3), "b": jnp.ones(3)}
    grads = jax.tree_util.tree_map(lambda p: 0.1 * p + 0.5, params)
    state = ADAM.init(params)
    lr = jnp.float32(1e-2)
    want = adam_step(params, state, grads, lr)
    got_on = gated_adam_step(jnp.bool_(True), params, state, grads, lr)
    got_off = gated_adam_step(jnp.bool_(False), params, state, grads, lr)
    for g, w in zip(jax.tree_util.tree_leaves(got_on), jax.tree_util.tree_leaves(want)):
        np.testing.assert_allclose(g, w, rtol=1e-6)  # a compiled branch may round an ulp apart
    for g, w in zip(jax.tree_util.tree_leaves(got_off), jax.tree_util.tree_leaves((params, state))):
        np.testing.assert_array_equal(g, w)
    assert not np.array_equal(got_on[0]["w"], params["w"])  # on really moves


@pytest.mark.parametrize("algo, moves", [("ddpg", [True, True, True, True]), ("td3", [True, False, True, False])])
def test_per_step_targets_move_with_tds_delayed_actor(algo, moves):
    # target_update=step: DDPG averages its targets at every update; TD3 (policy_delay 2) only
    # at the updates that move its actor (Fujimoto et al. 2018).
    overrides = [f"algo.name={algo}", "algo.hidden=16", "algo.depth=1", "algo.batch_size=8", "train.num_envs=4",
                 "train.eval.envs=2", "train.buffer_size=200", "train.her.strategy=none",
                 "algo.target_update=step"]
    trainer = one_run(make_train(config.load(None, overrides, check_env=False), probe_envs.ConstantReward()))
    setup = trainer.setup
    ts = trainer.init(jax.random.key(0))
    ts, _ = jax.jit(lambda s, k: collect(setup, s, k))(ts, jax.random.key(1))
    step = jax.jit(lambda s, k: update(setup, s, k))
    moved = []
    for i in range(len(moves)):
        algo_state, metrics = step(ts, jax.random.key(2 + i))
        assert float(metrics["skipped_updates"]) == 0.0
        before, after = jax.tree_util.tree_leaves(ts.algo.target_critic), jax.tree_util.tree_leaves(algo_state.target_critic)
        moved.append(any(not np.array_equal(a, b) for a, b in zip(after, before)))
        assert any(not np.array_equal(a, b) for a, b in zip(jax.tree_util.tree_leaves(algo_state.critic),
                                                            jax.tree_util.tree_leaves(ts.algo.critic)))
        ts = ts.replace(algo=algo_state)
    assert moved == moves


@pytest.mark.parametrize("actor_on", [True, False])
def test_targets_follow_ten_times_faster_while_the_gate_holds_the_actor(actor_on):
    # While frozen the critic evaluates one fixed policy: each target update counts as
    # FROZEN_TARGET_SPEEDUP of them (critic_gate.target_coef); once the actor trains, polyak.
    overrides = ["algo.name=ddpg", "algo.hidden=16", "algo.depth=1", "algo.batch_size=8", "train.num_envs=4",
                 "train.eval.envs=2", "train.buffer_size=200", "train.her.strategy=none",
                 "algo.target_update=step", "algo.polyak=0.9"]
    trainer = one_run(make_train(config.load(None, overrides, check_env=False), probe_envs.ConstantReward()))
    setup = trainer.setup
    ts = trainer.init(jax.random.key(0))
    ts, _ = jax.jit(lambda s, k: collect(setup, s, k))(ts, jax.random.key(1))
    ts = ts.replace(gate=ts.gate.replace(actor_on=jnp.asarray(actor_on)))
    algo_state, metrics = jax.jit(lambda s, k: update(setup, s, k))(ts, jax.random.key(2))
    assert float(metrics["skipped_updates"]) == 0.0
    coef = 0.9 if actor_on else 0.9 ** critic_gate.FROZEN_TARGET_SPEEDUP
    assert critic_gate.FROZEN_TARGET_SPEEDUP > 1
    for t0, online, t1 in zip(jax.tree_util.tree_leaves(ts.algo.target_critic),
                              jax.tree_util.tree_leaves(algo_state.critic),
                              jax.tree_util.tree_leaves(algo_state.target_critic)):
        np.testing.assert_allclose(t1, coef * t0 + (1 - coef) * online, rtol=1e-5, atol=1e-6)
