"""The training loop's pieces on their own, for tests and phase timings: one collection
(:func:`collect`), one cycle (:func:`cycle`), the end-of-epoch evaluation alone
(:func:`evaluation`), the evaluation envs as a batch of their own (:func:`eval_venv`), and
one run without the run axis (:func:`one_run`).
Training runs them fused inside :func:`rpl_jax.train.train_epoch`; these compute the same
from the same keys, which is what the tests compare."""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax

from envs.env import VecEnv
from rpl_jax.rollout import rollout
from rpl_jax.train import (Setup, Trainer, TrainState, cycle_after_rollout, eval_due, eval_keys, eval_metrics,
                           evaluated_values, init_train_state, insert_episodes, jit_placed, make_policy, nans,
                           train_epoch)


def eval_venv(setup: Setup) -> VecEnv:
    """The ``train.eval.envs`` evaluation episodes as one batch of envs."""
    return setup.placement.vec_env(setup.env, setup.loop.num_eval_envs)


def collect(setup: Setup, ts: TrainState, key: jax.Array) -> tuple[TrainState, dict]:
    """One exploring episode per env, inserted in the buffer and the normaliser."""
    traj = rollout(setup.venv, make_policy(setup, ts, False), setup.controller, key, setup.goal)
    return insert_episodes(setup, ts, traj)


def cycle(setup: Setup, ts: TrainState, key: jax.Array) -> tuple[TrainState, dict]:
    """Collect, then ``updates_per_cycle`` updates, then (per-cycle) targets: a training phase
    of :func:`rpl_jax.train.train_epoch` with its key split as the epoch splits it."""
    k_collect, k_updates = jax.random.split(key)
    traj = rollout(setup.venv, make_policy(setup, ts, False), setup.controller, k_collect, setup.goal)
    return cycle_after_rollout(setup, ts, traj, k_updates)


def evaluation(setup: Setup, ts: TrainState, key: jax.Array, epoch: jax.Array | None = None) -> dict:
    """The end-of-epoch evaluation on its own: what the epoch's evaluation phases compute with
    ``key`` (the deterministic policy on ``eval_chunks`` rollouts of ``setup.venv``, the first
    ``train.eval.envs`` episodes counted); NaN (and no env steps) on the epochs that
    ``train.eval.every`` skips. ``epoch`` (default ``ts.epoch``) decides: pass it unbatched
    when ``ts`` is one run inside a vmap, or the ``lax.cond`` becomes a select."""
    policy = make_policy(setup, ts, True)

    def chunk(_, k):
        return None, evaluated_values(setup, ts, rollout(setup.venv, policy, setup.controller, k, setup.goal))

    def run() -> dict:
        return eval_metrics(setup, jax.lax.scan(chunk, None, eval_keys(setup, key))[1])

    if setup.loop.eval_every == 1:
        return run()
    return jax.lax.cond(eval_due(setup, ts.epoch if epoch is None else epoch), run,
                        lambda: nans(jax.eval_shape(run)))


class OneRun(NamedTuple):
    """One run of a :class:`~rpl_jax.train.Trainer` without the leading run axis."""

    init: Callable
    """``init(key, hp=None) -> TrainState`` (jitted; ``hp`` defaults to the config's)."""
    epoch: Callable
    """``epoch(ts) -> (ts, metrics)`` (jitted, ``ts`` donated)."""
    setup: Setup


def one_run(trainer: Trainer) -> OneRun:
    """``trainer``'s init and epoch for one unbatched run: the same program as the trainer's
    over R = 1 runs (tests compare the two), easier to inspect."""
    setup = trainer.setup
    init = jit_placed(setup, lambda key, hp: init_train_state(setup, key, hp), False, takes_state=False)
    epoch = jit_placed(setup, lambda ts: train_epoch(setup, ts), False, takes_state=True)
    return OneRun(init=lambda key, hp=None: init(key, trainer.hp if hp is None else hp), epoch=epoch, setup=setup)
