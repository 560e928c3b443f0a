"""train.warmup_steps: the first env steps act uniformly at random and no update runs before
they are stored; evaluation stays deterministic; the warm-up ends where it says."""

import jax
import numpy as np
import pytest

from rpl_jax import config, train
from rpl_jax.rollout import eval_values, rollout
from rpl_jax.testing import reference
from rpl_jax.testing.probe_envs import PointGoal
from rpl_jax.testing.reference import one_run
from rpl_jax.train import make_train

# PointGoal: T = 10, so 4 envs make 40 env steps per cycle, 80 per epoch of 2 cycles.
SMALL = ["algo.hidden=16", "algo.depth=1", "algo.batch_size=32", "algo.target_update=step",
         "train.num_envs=4", "train.eval.envs=8", "train.cycles_per_epoch=2", "train.updates_per_cycle=5",
         "train.buffer_size=400", "train.epochs=3"]
WARM = "train.warmup_steps=100"  # ceil(100 / 40) = 3 random cycles; updates from the third on


def run(*extra: str, epochs: int = 2):
    trainer = make_train(config.load(None, SMALL + list(extra), check_env=False), PointGoal())
    ts0 = trainer.init([0, 1])
    init = jax.device_get(ts0.algo)
    ts, rows = ts0, []
    for _ in range(epochs):
        ts, m = trainer.epoch(ts)
        rows.append(jax.device_get(m))
    return init, jax.device_get(ts), rows


def stored_actions(ts, episodes: slice) -> np.ndarray:
    """The first run's stored actions of the episodes (buffer slots) ``episodes``, ``[E, T, A]``."""
    return np.asarray(ts.buffer.data["action"][0, episodes])


def step_change(actions: np.ndarray) -> float:
    """Mean |a_{t+1} - a_t| within episodes: 2/3 for independent U(-1, 1) draws, small for a
    deterministic actor along a smooth trajectory."""
    return float(np.mean(np.abs(np.diff(actions, axis=1))))


@pytest.fixture(scope="module")
def warm():
    return run(WARM)


def test_no_update_before_the_warmup_steps_are_stored(warm):
    init, _, rows = warm
    assert np.all(rows[0]["skipped_updates"] == 2 * 5)  # both cycles of epoch 0
    assert np.all(rows[1]["skipped_updates"] == 0)  # the third cycle reaches 100 steps and updates
    _, ts_epoch0, _ = run(WARM, epochs=1)
    for a, b in zip(jax.tree_util.tree_leaves(init), jax.tree_util.tree_leaves(ts_epoch0.algo)):
        np.testing.assert_array_equal(a, b)


def test_warmup_actions_are_uniform_and_ignore_the_exploration():
    """Two runs that differ only in the actor's exploration collect the same warm-up episodes;
    the episodes after it differ."""
    _, a, _ = run(WARM)
    _, b, _ = run(WARM, "algo.random_eps=0.0", "algo.noise_eps=0.0")
    warm_slots, later = slice(0, 12), slice(12, 16)  # 3 random cycles x 4 envs, then one cycle
    np.testing.assert_array_equal(stored_actions(a, warm_slots), stored_actions(b, warm_slots))
    actions = stored_actions(a, warm_slots)
    assert np.all(np.abs(actions) <= 1.0)
    assert 0.5 < np.std(actions) < 0.66, np.std(actions)  # U(-1, 1): 0.577; the init actor acts 0
    assert 0.55 < step_change(actions) < 0.8, step_change(actions)
    assert not np.array_equal(stored_actions(a, later), stored_actions(b, later))
    # Without exploration the cycle after the warm-up is the actor's own, not uniform draws.
    assert step_change(stored_actions(b, later)) < 0.2, step_change(stored_actions(b, later))


def test_evaluation_stays_deterministic():
    """The evaluation of a warm-up epoch is the deterministic policy's, as evaluated alone
    (exact: sparse rewards, the same episodes)."""
    trainer = one_run(make_train(config.load(None, SMALL + [WARM], check_env=False), PointGoal(reward_type="sparse")))
    ts = trainer.init(jax.random.key(3))
    k_eval = jax.random.split(ts.key, 3)[2]  # train_epoch's split: (next key, cycles, evaluation)
    new, metrics = trainer.epoch(ts)
    alone = jax.jit(lambda s, k: reference.evaluation(trainer.setup, s, k))(new, k_eval)
    for k in ("eval_success", "eval_return"):
        np.testing.assert_array_equal(metrics[k], alone[k], err_msg=k)


def test_ride_warms_up_its_exploring_rows_only():
    """In ``train.eval.mode: ride`` the riding rows still score the greedy policy the epoch
    started with (as a greedy rollout of all rows shows), while the exploring rows act at random."""
    trainer = one_run(make_train(config.load(None, SMALL + [WARM, "train.eval.mode=ride"], check_env=False),
                                 PointGoal()))
    setup, n = trainer.setup, 4
    ts = trainer.init(jax.random.key(5))
    k_rollout = train.epoch_keys(setup, ts)[1][0]  # the first cycle's rollout key
    greedy = jax.jit(lambda s, k: eval_values(jax.tree_util.tree_map(
        lambda x: x[n:], rollout(setup.phases.venv, train.make_policy(setup, s, True), None, k, True))))(ts, k_rollout)
    new, metrics = trainer.epoch(ts)
    np.testing.assert_allclose(metrics["eval_return"], np.mean(greedy["return"]), rtol=1e-6)
    assert float(metrics["skipped_updates"]) == 2 * 5
    assert 0.55 < step_change(np.asarray(new.buffer.data["action"][:8])) < 0.8


def test_a_negative_warmup_is_one_error_before_compiling():
    with pytest.raises(ValueError, match=r"train\.warmup_steps.*-5"):
        config.load(None, ["train.warmup_steps=-5"], check_env=False)
