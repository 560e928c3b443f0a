"""Data-parallel training (rpl_jax.sharding, rpl_jax.sharded_buffer).

Four CPU devices need ``XLA_FLAGS=--xla_force_host_platform_device_count=4`` before JAX
starts, so those checks run rpl_jax/testing/sharding_probe.py in a subprocess and read its JSON. The
layout rules and the sharded replay run here, on one device.

Tolerance of 4 devices against 1 (same config, 4 replay shards, 2 epochs x 2 cycles x 10
updates): the only difference is the order of floating-point sums, measured at 6e-8 for the
largest parameter difference (parameters up to 1.14), 2.6e-7 relative for the metrics and
3.6e-7 for the replay (2-core AMD EPYC with AVX-512, jax 0.10.2; the same 6e-8 and 3.6e-7
under XLA's default CPU flags and under the test session's, conftest.py, with which the probe
runs in 26 s instead of 44); the test allows 1e-5 for
parameters and rtol 1e-5 / atol 1e-5 for metrics, with counts and success rates equal.
Training moved the parameters by up to 0.044, over 1e3 times the tolerance (asserted). A
probe of 4 cycles x 20 updates per epoch is too long: on that CPU seed 0's actor ended the
first epoch 3.8e-4 apart on 1 and on 4 devices (critic and replay 1e-7 apart), where another
CPU measured 2.2e-7. Over many updates small-batch training amplifies last-bit
differences (Adam's steps on near-zero gradients are one way in: with its epsilon at 1e-4 that
seed agreed, but in tests/test_train.py's vmapped-seeds check another seed then diverged), so
the probe keeps each comparison short. Two processes of two CPU devices each stand in for two
hosts.
"""

import csv
import json
import os
import socket
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rpl_jax.testing.probe_envs import PointGoal
from rpl_jax import checkpoint, config, her
from rpl_jax.sharded_buffer import ShardedBuffer, make_sharded_buffer
from rpl_jax.train import make_train

HERE = os.path.dirname(os.path.abspath(__file__))
EXACT = ("actor_on", "actor_start_epoch", "buffer_episodes", "env_steps", "epoch", "eval_success", "nan_resets",
         "skipped_updates", "train_success")


def cpu_devices_flags(n: int) -> str:
    """This session's ``XLA_FLAGS`` (conftest.py's compile flags) plus ``n`` host CPU devices, for
    a child process."""
    return f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={n}"


@pytest.fixture(scope="module")
def probe():
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONPATH=os.path.dirname(HERE),
               # The test session's compile flags kept: the probe's 2 epochs of 2 x 10 updates agree
               # to the same last bits under them as under XLA's defaults (a longer probe of 4 x 20
               # updates parted on one seed under either set).
               XLA_FLAGS=cpu_devices_flags(4))
    done = subprocess.run([sys.executable, "-m", "rpl_jax.testing.sharding_probe"], env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def assert_metrics_close(a, b):
    assert a.keys() == b.keys()
    for k in a:
        x, y = np.asarray(a[k], np.float64), np.asarray(b[k], np.float64)
        if k in EXACT:
            np.testing.assert_array_equal(x, y, err_msg=k)
        else:
            np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-5, err_msg=k)


def test_four_devices_compute_what_one_does(probe):
    assert probe["devices_visible"] == 4
    assert len(probe["metrics_4"]) == 2
    for one, four in zip(probe["metrics_1"], probe["metrics_4"]):
        assert_metrics_close(one, four)
    assert probe["param_max_abs_diff"] < 1e-5 < probe["param_max_abs"]
    assert probe["replay_max_abs_diff"] < 1e-5
    assert probe["param_max_moved"] > 1e3 * 1e-5  # the runs agree on a training that went somewhere


def test_each_device_holds_its_replay_shard_and_only_all_reduces(probe):
    # [device id, first shard, end shard]: one replay shard per device, each on its own device.
    assert probe["replay_shards_by_device"] == [[d, d, d + 1] for d in range(4)]
    assert probe["params_replicated"]
    # Gradients, normaliser sums, metrics and the auto-reset test: no replay data moves.
    assert set(probe["collectives"]) == {"all-reduce"}


def test_checkpoint_of_four_devices_restores_on_four_and_on_one(probe):
    assert probe["restored_4_equal"]
    assert_metrics_close(probe["restored_on_1_metrics"][0], probe["restored_on_4_metrics"][0])


def test_single_seed_epoch_on_four_devices(probe):
    single, vmapped = probe["single_seed_4_metrics"], probe["metrics_1"][0]
    assert probe["single_seed_replay_split"] == 4
    for k, v in single.items():
        np.testing.assert_allclose(v, vmapped[k][0], rtol=1e-4, atol=1e-5, err_msg=k)


def test_layout_errors_name_the_value_and_the_device_count(probe):
    errors = probe["errors"]
    assert "train.num_envs: 6 is not divisible by the device count 4" in errors["num_envs"]
    assert "train.devices: 8 requested, but only 4 device(s) are visible" in errors["too_many_devices"]
    assert "train.replay_shards: 2 is not divisible by the device count 4" in errors["replay_shards"]


def test_config_checks_devices_before_jax_is_asked():
    with pytest.raises(ValueError) as e:
        config.load(None, ["train.devices=3", "train.num_envs=8", "train.eval.envs=9", "algo.batch_size=12"],
                    check_env=False)
    text = str(e.value)
    assert "train.num_envs: 8 is not divisible by the device count 3" in text
    assert "algo.batch_size" not in text and "train.eval.envs: 9" not in text
    for bad in ("0", "some", "2.5", "true"):
        with pytest.raises(ValueError, match="train.devices"):
            config.load(None, [f"train.devices={bad}"], check_env=False)
    with pytest.raises(ValueError, match="train.replay_shards: 3 is not divisible by the device count 2"):
        config.load(None, ["train.devices=2", "train.replay_shards=3"], check_env=False)
    assert config.load(None, ["train.devices=all"], check_env=False).train.devices == "all"
    assert "train.devices" not in config.static_config(config.load(None, [], check_env=False))


def test_more_devices_than_visible_fail_before_compiling():
    cfg = config.load(None, ["train.devices=2", "train.num_envs=8", "train.buffer_size=4000"], check_env=False)
    with pytest.raises(ValueError, match=f"train.devices: 2 requested, but only {jax.device_count()} device"):
        make_train(cfg, PointGoal())


def test_checkpoint_checks_the_replay_shards_not_the_devices(tmp_path):
    four = ["train.num_envs=4", "train.eval.envs=4", "train.replay_shards=4"]
    cfg = config.load(None, four, check_env=False)
    meta = {"format": checkpoint.FORMAT, "seeds": [0], "static_hash": config.static_hash(cfg),
            "config": config.to_nested(config.load(None, four + ["train.devices=4"], check_env=False))}
    ckpt = checkpoint.Checkpointer(str(tmp_path), cfg, [0], replay_shards=4)
    try:
        ckpt.check(dict(meta, replay_shards=4))  # saved on 4 devices, resumed on 1: same replay
        with pytest.raises(ValueError, match="replay shards: 2 in the checkpoint, 4 now; set train.replay_shards=2"):
            ckpt.check(dict(meta, replay_shards=2))
        with pytest.raises(ValueError, match="replay shards: 1 in the checkpoint"):
            ckpt.check(meta)  # saved before replay shards existed: one ring
    finally:
        ckpt.close()


T, G = 4, 2


def shard_episodes(ids):
    """Episodes whose achieved goal at step t is [id, t] and whose desired goal is [id, -1]."""
    ids = jnp.asarray(ids, jnp.float32)
    t = jnp.arange(T, dtype=jnp.float32)
    ag = jnp.stack(jnp.broadcast_arrays(ids[:, None], t[None]), axis=-1)
    desired = jnp.stack(jnp.broadcast_arrays(ids[:, None], -jnp.ones((1, T))), axis=-1)
    return {"obs": {"observation": ag, "achieved_goal": ag, "desired_goal": desired},
            "action": jnp.zeros((len(ids), T, 1)), "reward": jnp.zeros((len(ids), T)),
            "terminated": jnp.zeros((len(ids), T)), "next_obs": {"observation": ag, "achieved_goal": ag + 0.5}}


def test_sharded_replay_keeps_each_env_block_in_its_shard_and_her_within_episodes():
    buf = make_sharded_buffer(capacity_episodes=12, episode_length=T, insert_size=4, shards=2)
    assert isinstance(buf, ShardedBuffer) and buf.capacity == 12 and buf.ring.capacity == 6
    assert make_sharded_buffer(12, T, 4, 1).capacity == 12  # one shard: the plain ring
    with pytest.raises(ValueError, match="not divisible by the replay shard count 3"):
        make_sharded_buffer(12, T, 4, 3)
    state = buf.init(jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(x.shape[2:], x.dtype), shard_episodes([0])))
    insert = jax.jit(buf.insert)
    for k in range(2):  # envs 0, 1 feed shard 0 and envs 2, 3 shard 1; the second insert drops env 1
        lengths = jnp.array([T, 0 if k else T, T, 2])
        state = insert(state, shard_episodes([10 * k + e for e in range(4)]), lengths)
    np.testing.assert_array_equal(np.asarray(state.size), [3, 4])
    stored = np.asarray(state.data["obs"]["achieved_goal"][:, :, 0, 0])
    np.testing.assert_array_equal(stored[0, :3], [0, 1, 10])
    np.testing.assert_array_equal(stored[1, :4], [2, 3, 12, 13])

    def draw(ring, s, k, n):
        batch, idx = her.sample(ring, s, k, n, strategy="future", p=1.0, compute_reward=lambda a, g: a[..., 0] - g[..., 0])
        return batch, idx["t"]

    batch, t = buf.draw(state, jax.random.key(0), 4000, draw)
    ep_id = np.asarray(batch["obs"]["achieved_goal"][:, 0])
    goal = np.asarray(batch["obs"]["desired_goal"])
    np.testing.assert_array_equal(goal[:, 0], ep_id + 0.5)  # the goal comes from the same episode
    assert np.all(goal[:, 1] - 0.5 >= np.asarray(t))  # and from a step at or after the transition's
    half = len(ep_id) // 2
    assert set(ep_id[:half]) == {0, 1, 10} and set(ep_id[half:]) == {2, 3, 12, 13}  # shard order


def launch_hosts(tmp, *args):
    """``rpl-jax train ARGS --devices all`` as 2 processes (hosts) of 2 CPU devices each."""
    with socket.socket() as sock:
        sock.bind(("localhost", 0))
        port = sock.getsockname()[1]
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONPATH=os.path.dirname(HERE),
               XLA_FLAGS=cpu_devices_flags(2),
               JAX_CPU_COLLECTIVES_IMPLEMENTATION="gloo",
               JAX_COMPILATION_CACHE_DIR=str(tmp / "jax-cache"), JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0")
    procs = [subprocess.Popen([sys.executable, "-m", "rpl_jax.testing.probe_cli", "train", *map(str, args),
                               "--devices", "all", "--distributed", "--coordinator", f"localhost:{port}",
                               "--num-processes", "2", "--process-id", str(i)],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) for i in range(2)]
    outs = [p.communicate(timeout=400)[0] for p in procs]
    return [p.returncode for p in procs], outs


@pytest.mark.slow
def test_two_hosts_train_checkpoint_and_resume(tmp_path):
    import yaml

    cfg = tmp_path / "point.yaml"
    cfg.write_text(yaml.safe_dump({
        "env": {"name": "PointGoal"}, "algo": {"hidden": 16, "depth": 1, "batch_size": 32, "target_update": "step"},
        "train": {"num_envs": 4, "eval": {"envs": 4}, "epochs": 2, "cycles_per_epoch": 2, "updates_per_cycle": 5,
                  "buffer_size": 4000}}))
    run = tmp_path / "run"
    codes, outs = launch_hosts(tmp_path, cfg, "--out", run)
    assert codes == [0, 0], outs
    assert "devices: 4 x cpu on 2 hosts, 4 replay shard(s)" in outs[0]
    assert "epoch    1" in outs[0] and "epoch    1" not in outs[1]  # process 0 logs

    def rows():
        with open(run / "metrics.csv", newline="") as f:
            return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]

    first = rows()
    codes, outs = launch_hosts(tmp_path, "--resume", run, "--set", "train.epochs=3")
    assert codes == [0, 0], outs
    assert f"resumed {run} at epoch 2" in outs[1]
    resumed = rows()
    assert resumed[:2] == first and [int(float(r["epoch"])) for r in resumed] == [0, 1, 2]
    assert all(np.isfinite(float(resumed[-1][k])) for k in ("critic_loss", "eval_return"))
    assert (run / "policy" / "seed_0").is_dir()
