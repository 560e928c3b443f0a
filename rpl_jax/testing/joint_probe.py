"""Residual training of a toy P-controller on PointGoal, and a bitwise fingerprint of a run.

Uses only APIs that predate controller parameter learning, so the classic-path reference in
``tests/classic_rpl_reference.json`` was produced by the code before it (commit e7d035e),
running this module (then ``tests/joint_probe.py``) against that commit's package:

    git archive e7d035e | tar -x -C /tmp/rpl_old
    cd /tmp/rpl_old && JAX_PLATFORMS=cpu PYTHONPATH=.:tests python -c \\
        "import json, joint_probe; print(json.dumps(joint_probe.fingerprint(joint_probe.run())))"

(with this file copied to /tmp/rpl_old/tests/joint_probe.py and its probe_envs import pointed
at that tree's tests/probe_envs.py).

One value was re-recorded since: epoch 0's ``train_return`` (-2.862238883972168 ->
-2.8622384071350098), when collection and evaluation became phases of one scan (one rollout
program per epoch). The episodes, the buffer and the parameters are unchanged bit for bit
(``params_sha256`` is e7d035e's); XLA sums one cycle's returns in another order in the fused
program (3 float32 ulp on that cycle). The reference's ``burn_in_delta`` belonged to the loss-settling burn-in, which is gone (the
test drops it); :func:`run` takes the classic path through the residual recipe with its gate
and guard switched off (:func:`rpl_jax.testing.tiny.unguarded`).

The reference holds for the jax it was recorded with (``jax_version``); another jax compiles
other float programs, so the test skips there rather than compare bits across versions.
It is bitwise only on a CPU that rounds as the recording one did: on a 2-core AMD EPYC, the
code it was recorded with and the current code both gave other params bits and metrics 1 ulp
apart (epoch 0's ``eval_return``, epoch 1's ``critic_loss``), so on such a CPU the test
compares the metrics to float rounding (rtol 1e-5) instead.
"""

from __future__ import annotations

import hashlib

import jax
import jax.numpy as jnp
import numpy as np

from envs.controller import Controller
from rpl_jax import config
from rpl_jax.testing.probe_envs import PointGoal
from rpl_jax.testing.reference import one_run
from rpl_jax.testing.tiny import actor_on, unguarded
from rpl_jax.train import make_train

SMALL = ["algo.hidden=32", "algo.depth=2", "algo.batch_size=64", "algo.action_l2=0.05", "algo.residual=true",
         "algo.residual_scale=1.0", "env.controller=toy",
         "train.num_envs=8", "train.eval.envs=8", "train.cycles_per_epoch=2", "train.updates_per_cycle=10",
         "train.buffer_size=2000"]
GAIN = 0.2  # under-gained on purpose: a larger gain reaches the goal sooner


def toy_fn(obs, params, differentiable):
    """PointGoal moves by 0.2 * action: ``a = clip(gain * (goal - pos) / 0.2)``, ``[2]``."""
    del differentiable
    return jnp.clip(params["gain"] * (obs["desired_goal"] - obs["observation"]) / 0.2, -1.0, 1.0)


def toy_controller(**kwargs) -> Controller:
    return Controller("toy", toy_fn, {"gain": GAIN}, **kwargs)


def tunable_toy_controller() -> Controller:
    """The toy controller with ``gain`` tunable in [0.05, 1.0] (a registry factory)."""
    return toy_controller(ranges={"gain": (0.05, 1.0)})


def run(overrides=(), controller: Controller | None = None, epochs: int = 2, seed: int = 0):
    """``(final TrainState, [per-epoch metrics])`` of DDPG + HER on PointGoal with a controller,
    on the classic RPL path: the actor trains from epoch 0, unguarded, with a full-range residual
    (:func:`rpl_jax.testing.tiny.unguarded`)."""
    cfg = config.load(None, SMALL + list(overrides), check_env=False)
    with unguarded():
        trainer = one_run(make_train(cfg, PointGoal(), toy_controller() if controller is None else controller))
        ts = actor_on(trainer.init(jax.random.key(seed)))
        history = []
        for _ in range(epochs):
            ts, m = trainer.epoch(ts)
            history.append({k: float(v) for k, v in jax.device_get(m).items()})
    return ts, history


def fingerprint(result) -> dict:
    """sha256 of the learner's params (actor, critic, targets) and the metrics, exactly."""
    ts, history = result
    digest = hashlib.sha256()
    for leaf in jax.tree_util.tree_leaves((ts.algo.actor, ts.algo.critic, ts.algo.target_actor, ts.algo.target_critic)):
        digest.update(np.asarray(leaf).tobytes())
    return {"params_sha256": digest.hexdigest(), "metrics": history}
