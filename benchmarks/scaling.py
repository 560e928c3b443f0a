"""Data-parallel scaling: throughput on N devices / (N x throughput on one device), as JSON.

  python benchmarks/scaling.py --devices 1 2 4 8 configs/fetch_push/rpl_ddpg_her.yaml \
      --set train.num_envs=4096 algo.batch_size=4096 --out benchmarks/results/h100/scaling_push.json

Weak scaling (the default): the config's ``train.num_envs``, ``train.eval.envs``,
``algo.batch_size`` and ``train.buffer_size`` are per device, so N devices run N times the
envs, the batch and the replay (each device does the work of the one-device run on a replay
shard of the same size).
``--strong`` keeps the config's totals, which must then divide by every N. Each N is one
row: env steps/s of whole jitted epochs on the first N devices (collection, replay, HER,
updates and evaluation, see train_throughput.py) and ``efficiency`` = rate_N / (N x rate_1).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import jax

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from train_throughput import measure, write_rows  # noqa: E402

from rpl_jax import config as config_lib  # noqa: E402

SCALED = ("train.num_envs", "train.eval.envs", "algo.batch_size", "train.buffer_size")


def sized(path: str, overrides: list[str], devices: int, strong: bool):
    """The config on ``devices`` devices (sizes times ``devices`` unless ``strong``)."""
    base = config_lib.load(path, overrides)
    flat = config_lib.flat(base)
    scale = [] if strong else [f"{k}={flat[k] * devices}" for k in SCALED]
    return config_lib.load(path, list(overrides) + scale + [f"train.devices={devices}"])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("config", nargs="?", help="YAML experiment file (may also follow the --devices counts)")
    p.add_argument("--devices", nargs="+", default=["1", "2", "4", "8"], help="device counts, 1 first")
    p.add_argument("--strong", action="store_true", help="keep the config's total envs and batch (strong scaling)")
    p.add_argument("--epochs", type=int, default=2, help="timed epochs after the compiled one")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE")
    p.add_argument("--out", default=None)
    args = p.parse_args()
    if args.config is None and args.devices and not args.devices[-1].isdigit():
        args.config = args.devices.pop()  # `--devices 1 2 4 8 CONFIG`
    if args.config is None:
        p.error("a CONFIG file is required")
    if not all(d.isdigit() and int(d) > 0 for d in args.devices):
        p.error(f"--devices takes positive integers, got {' '.join(args.devices)}")
    args.devices = [int(d) for d in args.devices]
    if args.devices[0] != 1:
        p.error("--devices must start with 1 (the baseline of the efficiency)")
    counts = [n for n in args.devices if n <= jax.device_count()]
    if len(counts) < len(args.devices):
        print(f"skipping device counts above the {jax.device_count()} visible", file=sys.stderr)
    rows = []
    for n in counts:
        row = dict(measure(sized(args.config, args.set, n, args.strong), args.epochs), devices=n)
        row["efficiency"] = row["env_steps_per_second"] / (n * rows[0]["env_steps_per_second"]) if rows else 1.0
        rows.append(row)
        print(json.dumps(row), flush=True)
    write_rows(args, rows, device_count=jax.device_count(), process_count=jax.process_count(),
               scaling="strong" if args.strong else "weak")


if __name__ == "__main__":
    main()
