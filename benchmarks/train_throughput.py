"""Full-training throughput (collect + updates) against num_envs, one JSON row per size.

  python benchmarks/train_throughput.py configs/fetch_reach/sac.yaml --num-envs 1024 4096 \
      --set train.updates_per_cycle=50 --out sac.json

Each row: env steps/s of whole jitted epochs (collection, buffer insert, HER sampling,
gradient updates and the end-of-epoch evaluation), compile seconds, the update-to-data
ratio (gradient updates x batch size / env steps) and the task's solver settings (``physics``).
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import jax

import envs
from rpl_jax import config as config_lib
from rpl_jax import train as train_lib
from rpl_jax.train import make_train

try:  # run as a script (benchmarks/ on sys.path) or as a module
    from env_throughput import physics_settings
except ImportError:  # pragma: no cover
    from benchmarks.env_throughput import physics_settings


def trainer_for(cfg):
    """The trainer of a config: its task, and its controller when the policy is residual."""
    env, ctrl = envs.make_with_controller(cfg.env.name, cfg.env.controller, **cfg.env.overrides)
    return make_train(cfg, env, ctrl if cfg.algo.residual else None)


def measure(cfg, epochs: int) -> dict:
    trainer = trainer_for(cfg)
    ts = trainer.init([cfg.train.seed])  # one run (R = 1)
    t0 = time.perf_counter()
    ts, m = trainer.epoch(ts)
    jax.block_until_ready(m)
    compile_and_first = time.perf_counter() - t0
    times = []
    for _ in range(epochs):
        t0 = time.perf_counter()
        ts, m = trainer.epoch(ts)
        jax.block_until_ready(m)
        times.append(time.perf_counter() - t0)
    best = min(times)
    t = cfg.train
    steps = trainer.setup.steps_per_epoch
    updates = t.cycles_per_epoch * t.updates_per_cycle
    return {
        "algo": cfg.algo.name, "env": cfg.env.name, "residual": cfg.algo.residual, "eval_mode": cfg.train.eval.mode,
        "num_envs": t.num_envs, "env_steps_per_epoch": steps, "updates_per_epoch": updates,
        "batch_size": cfg.algo.batch_size, "utd": updates * cfg.algo.batch_size / steps,
        "epoch_seconds": best, "env_steps_per_second": steps / best,
        "first_epoch_seconds_with_compile": compile_and_first,
        "eval_success": float(m["eval_success"][0]),
        "buffer_bytes": trainer.buffer_nbytes,
        "physics": physics_settings(trainer.setup.env),
        "sample_chunk": train_lib.sample_chunk(trainer.setup),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("config")
    p.add_argument("--num-envs", type=int, nargs="+", default=[1024, 4096, 16384])
    p.add_argument("--epochs", type=int, default=2, help="timed epochs after the compiled one")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE")
    p.add_argument("--sample-chunk-bytes", type=int, default=None,
                   help="bytes of update batches drawn at once (rpl_jax.train.SAMPLE_CHUNK_BYTES; 0 = one "
                        "update's batch at a time)")
    p.add_argument("--out", default=None)
    args = p.parse_args()
    if args.sample_chunk_bytes is not None:
        if args.sample_chunk_bytes < 0:
            p.error(f"--sample-chunk-bytes {args.sample_chunk_bytes}: must be 0 or more")
        train_lib.SAMPLE_CHUNK_BYTES = args.sample_chunk_bytes
    rows = []
    for n in args.num_envs:
        cfg = config_lib.load(args.config, list(args.set) + [f"train.num_envs={n}"])
        row = measure(cfg, args.epochs)
        rows.append(row)
        print(json.dumps(row), flush=True)
    write_rows(args, rows)


def write_rows(args, rows: list[dict], **extra) -> None:
    """Prints the run's metadata (device, versions, config, ``extra``) and writes
    ``{"meta", "rows"}`` to ``args.out`` when given."""
    import mujoco

    meta = {"device": str(jax.devices()[0].device_kind), "jax": jax.__version__,
            "mujoco": mujoco.__version__, "python": platform.python_version(),
            "config": args.config, "set": args.set, **extra}
    print(json.dumps(meta))
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"meta": meta, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
