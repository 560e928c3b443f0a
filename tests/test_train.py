import glob
import os

import jax
import numpy as np
import pytest

from rpl_jax import checkpoint, config
from rpl_jax.testing.probe_envs import PointGoal
from rpl_jax.testing.reference import one_run
from rpl_jax.train import make_train, train_epoch

SMALL = ["algo.hidden=32", "algo.depth=2", "algo.batch_size=64", "algo.target_update=step", "algo.action_l2=0.05",
         "train.num_envs=8", "train.eval.envs=16", "train.cycles_per_epoch=4", "train.updates_per_cycle=40",
         "train.buffer_size=4000"]


@pytest.fixture(scope="module")
def trainer():
    return make_train(config.load(None, SMALL, check_env=False), PointGoal())


def leaves_equal(a, b):
    return all(jax.tree_util.tree_leaves(jax.tree_util.tree_map(lambda x, y: np.array_equal(x, y), a, b)))


def test_epoch_is_traced_once_and_learns(trainer):
    traces = []

    def counted(ts):
        traces.append(1)
        return train_epoch(trainer.setup, ts)

    counted_epoch = jax.jit(counted, donate_argnums=0)
    ts = one_run(trainer).init(jax.random.key(0))
    history = []
    for _ in range(10):
        ts, m = counted_epoch(ts)
        history.append(jax.device_get(m))
    assert len(traces) == 1
    last = history[-1]
    assert int(last["epoch"]) == 9 and float(last["env_steps"]) == 10 * 4 * 8 * 10
    assert int(last["buffer_episodes"]) == min(10 * 4 * 8, trainer.setup.buffer.capacity)
    assert all(np.isfinite(float(v)) for v in last.values())
    assert float(last["eval_success"]) >= 0.8, [float(h["eval_success"]) for h in history]


def test_library_epoch_compiles_once_and_donates(trainer):
    ts = trainer.init([0])
    for _ in range(3):
        old = ts
        ts, _ = trainer.epoch(ts)
    assert trainer.epoch._cache_size() == 1
    assert old.buffer.data["action"].is_deleted()


def test_stored_reward_is_compute_reward_on_the_original_goal(trainer):
    ts, _ = trainer.epoch(trainer.init([3]))
    ts = jax.tree_util.tree_map(lambda x: x[0], ts)  # the one run
    data, n = ts.buffer.data, int(ts.buffer.size)
    recomputed = trainer.setup.env.compute_reward(data["next_obs"]["achieved_goal"][:n], data["obs"]["desired_goal"][:n])
    np.testing.assert_allclose(data["reward"][:n], recomputed, rtol=1e-6)
    # Truncation (not termination) ends every PointGoal episode: all steps bootstrap.
    assert not np.any(np.asarray(data["terminated"][:n]))


def host_leaves(tree, run=None):
    """Host copies of every leaf (of run ``run`` of a vmapped state), PRNG keys as their key data."""
    leaves = jax.tree_util.tree_leaves(checkpoint.to_host(tree))
    return leaves if run is None else [x[run] for x in leaves]


def test_vmapped_seeds_equal_single_runs():
    """Each vmapped epoch, sliced to one seed, is that seed's single-run epoch from the same state.

    Both start every epoch from the same state (the vmapped one's slice) and an epoch is 2 cycles
    x 10 updates, so the comparison sees the rounding of 20 updates: measured up to 6e-8 on the
    parameters and 2.9e-6 relative on the metrics (5 seeds x 3 epochs, 2-core AMD EPYC with
    AVX-512, jax 0.10.2). With this file's 4 x 40 updates per epoch, 2 of those 15 epochs ended
    ~3e-4 apart: small-batch training amplifies last-bit differences over many updates, on some
    CPUs and seeds and not others.
    """
    cfg = config.load(None, SMALL + ["train.cycles_per_epoch=2", "train.updates_per_cycle=10"], check_env=False)
    trainer = make_train(cfg, PointGoal())
    single = one_run(trainer)
    ts = trainer.init([0, 1, 2])
    for seed in (0, 2):
        for a, b in zip(host_leaves(ts, seed), host_leaves(single.init(jax.random.key(seed)))):
            np.testing.assert_array_equal(a, b)  # the same initial state, bit for bit
    for _ in range(2):
        starts = {seed: jax.tree_util.tree_map(lambda x: x[seed], ts) for seed in (0, 2)}
        ts, m = trainer.epoch(ts)
        assert len(set(np.asarray(m["critic_loss"]).tolist())) == 3  # three different runs
        for seed, start in starts.items():
            alone, m_alone = single.epoch(start)
            for k, v in m_alone.items():
                np.testing.assert_allclose(m[k][seed], v, rtol=1e-5, atol=1e-6, err_msg=k)
            for a, b in zip(host_leaves(ts, seed), host_leaves(alone)):
                np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-5)  # params, optimiser, replay, keys


def test_make_train_rejects_mismatched_task():
    from rpl_jax.testing import probe_envs

    cfg = config.load(None, SMALL, check_env=False)  # HER on by default
    with pytest.raises(ValueError, match="needs a goal-conditioned task"):
        make_train(cfg, probe_envs.ObsReward())
    small_buffer = config.load(None, SMALL + ["train.buffer_size=70"], check_env=False)
    with pytest.raises(ValueError, match="fewer than train.num_envs"):
        make_train(small_buffer, PointGoal())


def test_train_command_writes_config_and_metrics(tmp_path, capsys):
    import argparse

    import yaml

    from rpl_jax.commands.train import add_train_parser

    cfg_path = tmp_path / "point.yaml"
    cfg_path.write_text(yaml.safe_dump({"env": {"name": "FetchReach"}}))
    parser = argparse.ArgumentParser()
    add_train_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["train", str(cfg_path), "--set", "algo.gama=0.9", "--out", str(tmp_path / "run")])
    with pytest.raises(ValueError, match="did you mean 'gamma'"):
        args.func(args)
    assert not os.path.exists(tmp_path / "run")

    import envs

    envs.register("PointGoal", "rpl_jax.testing.probe_envs:PointGoal")
    cfg_path.write_text(yaml.safe_dump({"env": {"name": "PointGoal"}, "train": {"epochs": 2}}))
    tiny = [x for s in SMALL for x in ("--set", s)] + ["--set", "train.cycles_per_epoch=1"]
    args = parser.parse_args(["train", str(cfg_path), *tiny, "--seeds", "2", "--out", str(tmp_path / "run")])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "replay buffer: 400 episodes x T=10" in out and "env steps/s" in out and "epoch    1" in out
    assert config.load(str(tmp_path / "run" / "config.yaml")).algo.hidden == 32
    rows = (tmp_path / "run" / "metrics.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 2 and rows[0].startswith("seed,wall_s,")


@pytest.mark.slow
@pytest.mark.parametrize("path", [p for p in sorted(glob.glob("configs/fetch_reach/*.yaml")) if "sweep" not in p])
def test_fetch_reach_dense_reaches_90_percent(path, tmp_path):
    import envs

    cfg = config.load(path)
    env = envs.make(cfg.env.name, **cfg.env.overrides)
    trainer = one_run(make_train(cfg, env))
    ts = trainer.init(jax.random.key(cfg.train.seed))
    best = 0.0
    for _ in range(cfg.train.epochs):  # the best epoch counts: stop at the first one at 0.9
        ts, m = trainer.epoch(ts)
        best = max(best, float(m["eval_success"]))
        if best >= 0.9:
            break
    assert best >= 0.9
