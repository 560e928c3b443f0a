"""``train.eval.mode: ride``: the evaluation envs ride along each cycle's collection rollout.

Checked here: training is the same as with the evaluation phase (the riding envs change no
training episode: resets, exploration noise and the controller's draws of the first num_envs
envs are those of a rollout of them alone); the riding episodes score the policy the epoch
started with and never reach the buffer; the lowered epoch still calls the physics from one
place and runs the actor once per step over all envs (``Algo.act_rows``: one matmul shape,
equal to exploring and greedy actions of the two parts); the options that judge an epoch's
own update are refused before any compile.
"""

import re

import jax
import numpy as np
import pytest
from test_shared_rollout import STICKY, MarkedPointGoal, physics_call_paths

from rpl_jax import checkpoint, config, train
from rpl_jax.rollout import eval_values, rollout
from rpl_jax.testing.probe_envs import PointGoal
from rpl_jax.testing.reference import one_run

N, E = 8, 4
BASE = ["algo.hidden=16", "algo.depth=1", "algo.batch_size=32", "algo.target_update=step", "algo.action_l2=0.05",
        f"train.num_envs={N}", f"train.eval.envs={E}", "train.updates_per_cycle=5", "train.buffer_size=800",
        "train.epochs=4"]


def make(mode, cycles, sticky, env=None):
    sets = BASE + [f"train.eval.mode={mode}", f"train.cycles_per_epoch={cycles}"]
    if sticky:
        sets += ["algo.residual=true", "env.controller=sticky_toy"]
    cfg = config.load(None, sets, check_env=False)
    return train.make_train(cfg, env or PointGoal(reward_type="sparse"), STICKY if sticky else None)


# What an epoch's evaluation writes into the state: the critic gap of its own episodes and the
# guard's figures.
EVALUATED = ("['gate']['gap']", "['gate']['kept_success']", "['gate']['ref_success']", "['gate']['ref_return']")


@pytest.mark.parametrize("cycles", [1, 2])
def test_training_is_the_phase_modes(cycles):
    phase, ride = one_run(make("phase", cycles, False)), one_run(make("ride", cycles, False))
    assert ride.setup.phases.venv.num_envs == N + E and ride.setup.phases.riding
    assert phase.setup.phases.venv.num_envs == N and not phase.setup.phases.riding
    a, b = phase.init(jax.random.key(3)), ride.init(jax.random.key(3))
    for epoch in range(2):  # short: small-batch training amplifies last-bit differences
        a, ma = phase.epoch(a)
        b, mb = ride.epoch(b)
        for k in ("train_success", "train_return", "critic_loss", "actor_loss", "buffer_episodes"):
            np.testing.assert_allclose(mb[k], ma[k], rtol=1e-5, err_msg=f"epoch {epoch}: {k}")
    assert float(mb["buffer_episodes"]) == 2 * cycles * N  # the riding episodes are not stored
    ha, hb = checkpoint.to_host(a), checkpoint.to_host(b)
    flat_a, flat_b = jax.tree_util.tree_leaves_with_path(ha), jax.tree_util.tree_leaves(hb)
    for (path, x), y in zip(flat_a, flat_b):
        if jax.tree_util.keystr(path) in EVALUATED:
            continue  # the two modes evaluate different episodes
        np.testing.assert_allclose(y, x, rtol=1e-5, atol=1e-6, err_msg=jax.tree_util.keystr(path))


def test_riding_episodes_score_the_policy_the_epoch_started_with():
    trainer = one_run(make("ride", 2, False, env=PointGoal(reward_type="dense")))  # a return that sees any change
    setup = trainer.setup
    ts, _ = trainer.epoch(trainer.init(jax.random.key(5)))  # a trained actor and normaliser
    k_rollout = train.epoch_keys(setup, ts)[1][0]  # the first cycle's rollout key
    greedy = jax.jit(lambda s, k: eval_values(jax.tree_util.tree_map(
        lambda x: x[N:], rollout(setup.phases.venv, train.make_policy(setup, s, True), setup.controller, k, True))))
    ref = greedy(ts, k_rollout)
    before = checkpoint.to_host(ts.algo.actor)
    new, metrics = trainer.epoch(ts)
    np.testing.assert_array_equal(metrics["eval_success"], np.mean(ref["success"]))
    np.testing.assert_allclose(metrics["eval_return"], np.mean(ref["return"]), rtol=1e-6)
    # The policy the epoch ends with is another one: the actor learned during the epoch.
    moved = [np.max(np.abs(x - y)) for x, y in zip(jax.tree_util.tree_leaves(before),
                                                    jax.tree_util.tree_leaves(checkpoint.to_host(new.algo.actor)))]
    assert max(moved) > 1e-3


def test_the_lowered_ride_epoch_calls_the_physics_from_one_place():
    env = MarkedPointGoal()
    trainer = make("ride", 2, False, env=env)
    ts = jax.eval_shape(lambda: trainer.init([0, 1]))
    assert physics_call_paths(trainer.epoch.lower(ts).as_text()) == 1


@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac"])
def test_act_rows_explores_the_head_and_is_greedy_on_the_tail(algo):
    cfg = config.load(None, BASE + [f"algo.name={algo}"], check_env=False)
    trainer = one_run(train.make_train(cfg, PointGoal(reward_type="sparse")))
    setup, ts = trainer.setup, trainer.init(jax.random.key(0))
    x = jax.random.normal(jax.random.key(1), (N + E, setup.x_dim))
    key = jax.random.key(2)
    rows = setup.algo.act_rows(ts.algo, x, key, ts.hp, N)
    np.testing.assert_allclose(rows[:N], setup.algo.act(ts.algo, x[:N], key, ts.hp, False), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(rows[N:], setup.algo.act(ts.algo, x[N:], key, ts.hp, True), rtol=1e-6, atol=1e-7)
    assert not np.allclose(rows[:N], setup.algo.act(ts.algo, x[:N], key, ts.hp, True))  # the head explores


@pytest.mark.parametrize("mode,rows", [("phase", N), ("ride", N + E)])
def test_each_rollout_step_runs_the_actor_once_over_all_its_envs(mode, rows):
    """One forward pass per control step in the lowered epoch: the phase mode's traced exploring /
    greedy switch and the ride mode's two kinds of env both sample from it. The ride mode's two
    passes over different rows were the bug (two matmul shapes that no compiler pass merges; on
    a GPU each shape is another autotuned kernel); the phase mode's two identical passes were
    merged by XLA on the CPU anyway."""
    trainer = make(mode, 2, False, env=MarkedPointGoal())
    ts = jax.eval_shape(lambda: trainer.init([0, 1]))
    text = trainer.epoch.lower(ts).as_text()
    d = trainer.setup.x_dim
    first_layer = re.findall(rf"stablehlo\.dot_general.*?: \(tensor<2x(\d+)x{d}xf32>, tensor<2x{d}x16xf32>\)", text)
    counts = {int(r): first_layer.count(r) for r in set(first_layer)}
    assert counts.pop(trainer.setup.loop.batch_size, None)  # the updates' actor passes
    assert counts == {rows: 1}, f"actor first-layer passes by rows: {counts}"


def test_options_that_judge_the_epochs_own_update_are_refused():
    sets = BASE + ["train.eval.mode=ride", "train.eval.every=2", "train.keep_best=true", "algo.residual=true",
                   "env.controller=sticky_toy",
                   "train.devices=2"]
    with pytest.raises(ValueError) as err:
        config.load(None, sets, check_env=False)
    msg = str(err.value)
    for needle in ("needs train.eval.every 1, got 2", "train.keep_best", "train.devices 2",
                   "residual training's evaluation guard judges"):
        assert needle in msg, needle
    with pytest.raises(ValueError, match="train.eval.mode: 'riding' is not one of phase, ride"):
        config.load(None, BASE + ["train.eval.mode=riding"], check_env=False)
