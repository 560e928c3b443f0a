"""``rpl-jax train CONFIG [--set k=v ...] [--seeds N] [--out DIR]``.

Validates the config (all errors at once, before compiling), prints the replay memory, then
runs one jitted, seed-vmapped call per epoch and prints one metrics line per epoch. The run
directory gets ``config.yaml`` (resolved) and ``metrics.csv`` (one row per seed and epoch).
"""

from __future__ import annotations

import argparse
import csv
import os
import time

from rpl_jax import config as config_lib

# Metrics printed on the per-epoch line (mean over seeds), in this order.
SHOWN = ("eval_success", "eval_return", "train_success", "critic_loss", "actor_loss", "q_mean", "actor_on")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer (> 0), got {value}")
    return value


def add_train_parser(subparsers) -> argparse.ArgumentParser:
    """Adds the ``train`` sub-command to an ``argparse`` sub-parser group."""
    p = subparsers.add_parser("train", help="train DDPG / TD3 / SAC (+HER, residual) from a YAML config")
    p.add_argument("config", help="YAML experiment file, e.g. configs/fetch_reach/ddpg.yaml")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="dotted override, e.g. --set algo.actor_lr=3e-4 (repeatable)")
    p.add_argument("--seeds", type=_positive_int, default=1, help="independent runs vmapped in one call")
    p.add_argument("--out", default=None, help="run directory (default runs/<config name>-<time>)")
    p.set_defaults(func=run_train)
    return p


def run_train(args) -> int:
    """Runs the ``train`` command; config errors raise one ``ValueError`` before compiling."""
    cfg = config_lib.load(args.config, args.overrides)
    import envs
    import jax
    import numpy as np

    from rpl_jax.train import make_train

    env, ctrl = envs.make_with_controller(cfg.env.name, cfg.env.controller, **cfg.env.overrides)
    trainer = make_train(cfg, env, ctrl)
    out = args.out or os.path.join("runs", f"{os.path.splitext(os.path.basename(args.config))[0]}-{time.strftime('%Y%m%d-%H%M%S')}")
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "config.yaml"), "w") as f:
        f.write(config_lib.dump(cfg))
    per_seed = trainer.buffer_nbytes
    print(f"replay buffer: {trainer.setup.buffer.capacity} episodes x T={trainer.setup.buffer.episode_length}, "
          f"{per_seed / 2**20:.1f} MiB per seed, {args.seeds * per_seed / 2**20:.1f} MiB for {args.seeds} seed(s)")
    print(f"device: {jax.devices()[0].device_kind}; run dir: {out}")

    seeds = [cfg.train.seed + i for i in range(args.seeds)]
    ts = trainer.init_seeds(seeds)
    steps = args.seeds * trainer.setup.steps_per_epoch
    with open(os.path.join(out, "metrics.csv"), "w", newline="") as f:
        writer = None
        for epoch in range(cfg.train.epochs):
            start = time.perf_counter()
            ts, metrics = trainer.epoch_seeds(ts)
            metrics = jax.device_get(metrics)
            elapsed = time.perf_counter() - start
            if writer is None:
                writer = csv.DictWriter(f, fieldnames=["seed", "wall_s", *sorted(metrics)])
                writer.writeheader()
            for i, seed in enumerate(seeds):
                writer.writerow({"seed": seed, "wall_s": f"{elapsed:.3f}", **{k: float(v[i]) for k, v in metrics.items()}})
            f.flush()
            shown = "  ".join(f"{k} {float(np.mean(metrics[k])):.4g}" for k in SHOWN if k in metrics)
            env_steps = (epoch + 1) * trainer.setup.steps_per_epoch
            print(f"epoch {epoch:4d}  env_steps {env_steps}  {shown}  ({steps / elapsed:,.0f} env steps/s)", flush=True)
    return 0
