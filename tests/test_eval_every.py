"""train.eval.every: evaluation only every k epochs (and after the last), training unchanged."""

import jax
import numpy as np
import pytest

from rpl_jax import config
from rpl_jax.testing.probe_envs import PointGoal
from rpl_jax.train import make_train

SMALL = ["algo.hidden=16", "algo.depth=1", "algo.batch_size=32", "algo.target_update=step", "algo.action_l2=0.05",
         "train.num_envs=4", "train.eval.envs=8", "train.cycles_per_epoch=2", "train.updates_per_cycle=5",
         "train.buffer_size=400", "train.epochs=5"]
EVAL = ("eval_success", "eval_return", "eval_critic_value", "eval_seen_value", "eval_abs_seen_value", "critic_gap")
# Held from the last evaluation: NaN until the first one, then that evaluation's success.
HELD = ("kept_eval_success",)


def run(every: int):
    trainer = make_train(config.load(None, SMALL + [f"train.eval.every={every}"], check_env=False), PointGoal())
    ts = trainer.init([0, 1])
    rows = []
    for _ in range(5):
        ts, m = trainer.epoch(ts)
        rows.append(jax.device_get(m))
    return trainer, ts, rows


@pytest.fixture(scope="module")
def runs():
    return run(1), run(2)


def test_skipped_epochs_have_nan_and_the_rest_match(runs):
    (_, _, every1), (_, _, every2) = runs
    evaluated = [1, 3, 4]  # (epoch + 1) % 2 == 0, and the last of train.epochs = 5
    for e in range(5):
        for k in EVAL:
            if e in evaluated:
                np.testing.assert_array_equal(every2[e][k], every1[e][k])
                assert np.all(np.isfinite(every2[e][k]))
            else:
                assert np.all(np.isnan(every2[e][k])), (e, k, every2[e][k])
        for k, v in every1[e].items():
            if k not in EVAL + HELD:  # training metrics: identical whatever the evaluation schedule
                np.testing.assert_array_equal(every2[e][k], v, err_msg=f"epoch {e} {k}")


def test_training_state_does_not_depend_on_eval_every(runs):
    (_, ts1, _), (_, ts2, _) = runs
    for a, b in zip(jax.tree_util.tree_leaves(ts1.algo), jax.tree_util.tree_leaves(ts2.algo)):
        np.testing.assert_array_equal(a, b)


def test_the_skip_is_a_real_branch_under_the_seed_vmap(runs):
    """A batched predicate would turn the cond into a select that runs the evaluation anyway.
    The epoch has other conditionals (training vs evaluation phase, the actor gate), so the
    skip must add one of its own to the program evaluating every epoch."""
    (trainer1, ts1, _), (trainer, ts, _) = runs

    def conditionals(t, s):
        text = t.epoch.lower(s).as_text()
        return text.count("stablehlo.case") + text.count("stablehlo.if")

    assert conditionals(trainer, ts) == conditionals(trainer1, ts1) + 1


def test_eval_every_must_be_positive():
    with pytest.raises(ValueError, match="train.eval.every"):
        config.load(None, SMALL + ["train.eval.every=0"], check_env=False)
