"""Faults injected into a run: physics that blows up to huge finite values is reset and
counted like NaN."""


import glob
import os
import shutil
import struct
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import yaml

from rpl_jax import checkpoint, runner
from rpl_jax.cli import main
from rpl_jax.testing import probe_cli

N, BAD, STEP = 6, (1, 4), 6  # T = 10: a bad env diverges once per rollout, at its 6th step


def test_huge_finite_physics_or_observations_count_as_diverged():
    from rpl_jax.env import DIVERGENCE_BOUND, EnvState, VecEnv, finite_mask
    from rpl_jax.testing.probe_envs import DivergingPoint

    def state(obs, data):
        return EnvState(data=data, obs=obs, reward=jnp.zeros(3), done=jnp.zeros(3), truncated=jnp.zeros(3))

    fine = jnp.zeros((3, 2))
    huge = fine.at[1, 0].set(1e9)
    assert finite_mask(state(huge, fine)).tolist() == [True, True, True]  # no bound: finite is fine
    assert finite_mask(state(huge, fine), DIVERGENCE_BOUND).tolist() == [True, False, True]
    assert finite_mask(state(fine, {"pos": -huge}), DIVERGENCE_BOUND).tolist() == [True, False, True]
    assert finite_mask(state(fine.at[2, 1].set(-1e5), fine), DIVERGENCE_BOUND).tolist() == [True, True, True]

    class Loose(DivergingPoint):
        divergence_bound = 1e10  # a task whose values may be this large

    def diverged(env):  # one step of a VecEnv whose bad envs jump to 1e9 at their first step
        venv = VecEnv(env, N)
        return venv.step(venv.reset(jax.random.key(0)), jnp.zeros((N, 2))).info["diverged"].tolist()

    assert diverged(DivergingPoint(BAD, 1, value=1e9)) == [float(i in BAD) for i in range(N)]
    assert diverged(Loose(BAD, 1, value=1e9)) == [0.0] * N


def test_training_counts_huge_finite_physics_as_nan_resets_and_stores_none_of_it():
    from rpl_jax import config, train
    from rpl_jax.testing.probe_envs import DivergingPoint

    sets = ["algo.hidden=16", "algo.depth=1", "algo.batch_size=32", "algo.target_update=step", f"train.num_envs={N}",
            "train.num_eval_envs=6", "train.cycles_per_epoch=1", "train.updates_per_cycle=1", "train.buffer_size=400"]
    setup = train.make_setup(config.load(None, sets, check_env=False), DivergingPoint(BAD, STEP, value=1e9))
    ts = jax.jit(lambda k: train.init_train_state(setup, k, config.hparams(setup.cfg, 2)))(jax.random.key(0))
    ts, metrics = jax.jit(lambda s, k: train.collect(setup, s, k))(ts, jax.random.key(1))
    assert int(metrics["nan_resets"]) == len(BAD)
    stored = jax.device_get(ts.buffer.data)
    assert all(np.all(np.abs(x) < 1e3) for x in jax.tree_util.tree_leaves(stored) if x.dtype.kind == "f")
    assert all(np.all(np.abs(x) < 1e3) for x in jax.tree_util.tree_leaves(jax.device_get(ts.norm)) if x.dtype.kind == "f")
    np.testing.assert_array_equal(np.asarray(ts.buffer.length)[:N], [STEP - 1 if i in BAD else 10 for i in range(N)])
