"""``python -m rpl_jax.testing.sharding_probe``: PointGoal trained on 1 and on 4 devices, as one JSON line.

Run it with ``XLA_FLAGS=--xla_force_host_platform_device_count=4`` (four CPU devices; the flag
only acts before JAX starts, hence a script: tests/test_sharding.py runs it in a subprocess).
Both runs use 4 replay shards, 8 envs and a batch of 64 over 2 vmapped seeds, so they are the
same mathematics; the JSON holds their metrics and largest parameter differences, where the
4-device run keeps its replay and parameters, the collectives of its compiled epoch, a
checkpoint round trip (4 devices -> host -> 4 devices, and -> 1 device) and the layout errors.
"""

from __future__ import annotations

import json
import re

import jax
import numpy as np

from rpl_jax import checkpoint, config
from rpl_jax.testing.probe_envs import PointGoal
from rpl_jax.train import make_train

# 2 cycles x 10 updates per epoch: over many more updates small-batch training amplifies the
# last-bit differences of the two layouts' sums (tests/test_sharding.py gives the figures).
SMALL = ["algo.hidden=32", "algo.depth=2", "algo.batch_size=64", "algo.target_update=step", "algo.action_l2=0.05",
         "train.num_envs=8", "train.eval.envs=16", "train.cycles_per_epoch=2", "train.updates_per_cycle=10",
         "train.buffer_size=4000", "train.replay_shards=4"]
SEEDS = [0, 1]
EPOCHS = 2
COLLECTIVE = re.compile(r"\b(all-gather|all-reduce|reduce-scatter|all-to-all|collective-permute|collective-broadcast)"
                        r"(-start)?\(")


def trainer(devices):
    return make_train(config.load(None, SMALL + [f"train.devices={devices}"], check_env=False), PointGoal())


def host(tree):
    return jax.tree_util.tree_map(np.asarray, jax.device_get(tree))


def max_diffs(a, b):
    """Largest absolute and relative (to max |a|, per leaf) differences over two pytrees."""
    abs_d, rel_d = 0.0, 0.0
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        d = float(np.max(np.abs(np.asarray(x, np.float64) - np.asarray(y, np.float64)), initial=0.0))
        abs_d = max(abs_d, d)
        rel_d = max(rel_d, d / max(float(np.max(np.abs(x), initial=0.0)), 1e-12))
    return abs_d, rel_d


def collectives(compiled_text):
    """``{op: count}`` of the collectives in a compiled module's HLO text."""
    counts = {}
    for line in compiled_text.splitlines():
        m = COLLECTIVE.search(line)
        if m and "=" in line.split(m.group(0))[0]:
            counts[m.group(1)] = counts.get(m.group(1), 0) + 1
    return counts


def train(t, epochs=EPOCHS, ts=None):
    ts = t.init(SEEDS) if ts is None else ts
    history = []
    for _ in range(epochs):
        ts, m = t.epoch(ts)
        history.append({k: np.asarray(v).tolist() for k, v in host(m).items()})
    return ts, history


def layout_error(overrides):
    try:
        make_train(config.load(None, SMALL + overrides, check_env=False), PointGoal())
    except ValueError as e:
        return str(e)
    return None


def main():
    out = {"devices_visible": jax.device_count()}
    one, four = trainer(1), trainer(4)
    ts1, hist1 = train(one)
    ts4 = four.init(SEEDS)
    params0 = host((ts4.algo.actor, ts4.algo.critic))
    out["collectives"] = collectives(four.epoch.lower(ts4).compile().as_text())
    ts4, hist4 = train(four, ts=ts4)
    out["metrics_1"], out["metrics_4"] = hist1, hist4
    params1 = host((ts1.algo.actor, ts1.algo.critic))
    params4 = host((ts4.algo.actor, ts4.algo.critic))
    out["param_max_abs_diff"], out["param_max_rel_diff"] = max_diffs(params1, params4)
    out["param_max_abs"] = max(float(np.max(np.abs(x))) for x in jax.tree_util.tree_leaves(params1))
    out["param_max_moved"], _ = max_diffs(params0, params4)  # how far training took the parameters
    out["replay_max_abs_diff"], _ = max_diffs(host(ts1.buffer.data), host(ts4.buffer.data))

    storage = ts4.buffer.data["action"]  # [seeds, shards, capacity / shards, T, A]
    out["replay_shards_by_device"] = sorted(
        [s.device.id, s.index[1].start, s.index[1].stop] for s in storage.addressable_shards)
    out["params_replicated"] = all(x.sharding.is_fully_replicated for x in jax.tree_util.tree_leaves(ts4.algo))

    # A checkpoint's host copy, restored onto 4 devices and onto 1 (same replay shards).
    saved = checkpoint.to_host(ts4)
    template = jax.eval_shape(lambda: four.init(SEEDS))
    ts4, cont4 = train(four, 1, four.place(checkpoint.from_host(saved, template)))
    _, again4 = train(four, 1, four.place(checkpoint.from_host(saved, template)))
    _, cont1 = train(one, 1, one.place(checkpoint.from_host(saved, template)))
    out["restored_4_equal"] = again4 == cont4
    out["restored_on_1_metrics"], out["restored_on_4_metrics"] = cont1, cont4

    # One run (R = 1) on 4 devices (what the benchmarks time).
    single = four.init(SEEDS[:1])
    single, m = four.epoch(single)
    out["single_seed_4_metrics"] = {k: float(np.asarray(v)[0]) for k, v in host(m).items()}
    out["single_seed_replay_split"] = len(single.buffer.data["action"].sharding.device_set)

    out["errors"] = {
        "num_envs": layout_error(["train.devices=all", "train.num_envs=6", "train.replay_shards=null"]),
        "too_many_devices": layout_error(["train.devices=8", "train.replay_shards=8"]),
        "replay_shards": layout_error(["train.devices=all", "train.replay_shards=2"]),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
