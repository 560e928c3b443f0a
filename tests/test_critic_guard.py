"""The residual recipe's safety property on a probe task: an actor epoch that follows an
immature critic and wrecks a perfect controller is not kept (rpl_jax.critic_gate).

The probe: a 2-D point reaching its goal, under a proportional controller that succeeds in
every episode. An unsafe actor update (learning rate 0.1, no L2 anchor, a full-range
residual, a critic that has seen one epoch) provably drops the evaluation's success; the
guard must hand back the controller's actor, bit for bit. With the guard switched off (its
tolerances infinite) the same epoch keeps the wrecked actor, so this test fails without it.
"""

import jax
import jax.numpy as jnp
import numpy as np

from envs.controller import Controller
from rpl_jax import critic_gate
from rpl_jax.testing.probe_envs import PointGoal
from rpl_jax.testing.reference import one_run
from rpl_jax.testing.tiny import tiny_cfg
from rpl_jax.train import make_train


def reach(obs, params, differentiable):
    return jnp.clip(params["gain"] * (obs["desired_goal"] - obs["observation"]), -1.0, 1.0)


REACH = Controller("reach", reach, {"gain": jnp.float32(5.0)})
UNSAFE = {"algo.actor_lr": 0.1, "algo.action_l2": 0.0, "algo.residual_scale": 1.0, "train.eval.envs": 32,
          "train.num_envs": 32, "train.updates_per_cycle": 20}


def unsafe_epoch():
    """(metrics of the frozen epoch, metrics of the first actor epoch, actor before, actor after)."""
    trainer = one_run(make_train(tiny_cfg("algo.residual=true", "env.controller=reach", **UNSAFE), PointGoal(), REACH))
    ts = trainer.init(jax.random.key(0))
    ts, frozen = trainer.epoch(ts)
    ts = ts.replace(gate=ts.gate.replace(actor_on=jnp.asarray(True)))  # start the actor now
    before = jax.tree_util.tree_map(np.asarray, ts.algo.actor)
    ts, m = trainer.epoch(ts)
    return frozen, m, before, jax.tree_util.tree_map(np.asarray, ts.algo.actor)


def same(a, b):
    return all(jax.tree_util.tree_leaves(jax.tree_util.tree_map(np.array_equal, a, b)))


def test_an_actor_epoch_that_wrecks_the_controller_is_not_kept():
    frozen, m, before, after = unsafe_epoch()
    controller = float(frozen["eval_success"])
    assert controller == 1.0
    # The threat is real: the epoch's own actor drops the success (and the critic overestimates it).
    assert float(m["eval_success"]) < controller - 0.3
    assert float(m["critic_gap"]) > critic_gate.GAP
    # The guard hands back the controller's actor and reports the kept policy's success.
    assert float(m["actor_kept"]) == 0.0
    assert same(before, after)
    assert float(m["kept_eval_success"]) == controller


def test_without_the_guard_the_wrecked_actor_is_kept(monkeypatch):
    monkeypatch.setattr(critic_gate, "SUCCESS_DROP", float("inf"))
    monkeypatch.setattr(critic_gate, "RETURN_DROP", float("inf"))
    frozen, m, before, after = unsafe_epoch()
    assert float(m["actor_kept"]) == 1.0 and not same(before, after)
    assert float(m["kept_eval_success"]) < float(frozen["eval_success"]) - 0.3
