"""A learning check that can fail: HER solves a sparse goal task that fails without it."""

import jax

from rpl_jax import config
from rpl_jax.testing.probe_envs import PointGoal
from rpl_jax.testing.reference import one_run
from rpl_jax.train import make_train

SMALL = ["algo.hidden=64", "algo.depth=2", "algo.batch_size=128", "algo.target_update=step",
         "algo.action_l2=0.05", "train.num_envs=16", "train.eval.envs=64", "train.cycles_per_epoch=5",
         "train.updates_per_cycle=40", "train.buffer_size=20000"]


def eval_success_history(strategy: str, epochs: int = 6) -> list[float]:
    # Sparse reward with a 5 cm radius: random exploration almost never reaches the goal.
    env = PointGoal("sparse", threshold=0.05)
    trainer = one_run(make_train(config.load(None, SMALL + [f"train.her.strategy={strategy}"], check_env=False), env))
    ts, history = trainer.init(jax.random.key(0)), []
    for _ in range(epochs):
        ts, m = trainer.epoch(ts)
        history.append(float(m["eval_success"]))
    return history


def test_her_solves_sparse_goals_that_ddpg_alone_does_not():
    with_her = eval_success_history("future")
    without = eval_success_history("none")
    assert with_her[-1] >= 0.9, with_her
    assert max(without) <= 0.2, without
