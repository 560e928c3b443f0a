"""Where an epoch's time goes: compile and run time of each phase, seeds vmapped as in training.

  python benchmarks/epoch_breakdown.py configs/fetch_push/rpl_ddpg_her.yaml --seeds 5 --out b.json

Phases, each jitted on its own over the seed axis (the pieces of ``rpl_jax.train.train_epoch``):
``collect`` (one exploring episode per env, buffer insert, normaliser update), ``updates``
(one cycle's ``updates_per_cycle`` gradient updates, a ``lax.scan``), ``evaluate`` (the
deterministic episodes: ``eval_chunks`` rollouts of the training envs, the first
``train.eval.envs`` counted) and the whole ``epoch``. Per phase: compile seconds (trace +
lower + compile, no execution; ``*_trace_s``: the tracing alone) and the best of
``--repeats`` timed calls. The per-epoch estimate is ``cycles x (collect + updates) +
evaluate``; its gap to the measured epoch is what the fused epoch saves or loses. The epoch
traces the rollout once for collection and evaluation alike, so its compile is about
collect + updates, not the sum of the three. ``--trace DIR``
also writes a JAX profiler trace of two whole epochs (open with TensorBoard's profile plugin
or Perfetto) and puts its per-line summary (``trace_summary.py``: busy time and the ops with
the most time on each device stream) into the JSON row, which is small enough to copy back
from a remote GPU machine when the trace is not.
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp

from envs.env import vmap_runs
from rpl_jax import config as config_lib
from rpl_jax.testing.reference import collect, evaluation
from rpl_jax.train import train_runs_epoch, updates

try:  # run as a script (benchmarks/ on sys.path) or as a module
    import trace_summary
    from train_throughput import trainer_for, write_rows
except ImportError:  # pragma: no cover
    from benchmarks import trace_summary
    from benchmarks.train_throughput import trainer_for, write_rows


def timed(fn, *args, repeats: int) -> tuple[float, float, object, float]:
    """(compile s, best run s, last output, trace s) of ``jax.jit(fn)(*args)``; compile s is
    trace + lower + compile, trace s its Python tracing alone. No donation, so the same inputs
    can be replayed."""
    t0 = time.perf_counter()
    traced = jax.jit(fn).trace(*args)
    trace_s = time.perf_counter() - t0
    compiled = traced.lower().compile()
    compile_s = time.perf_counter() - t0
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = compiled(*args)
        jax.block_until_ready(out)
        best = min(best, time.perf_counter() - t0)
    return compile_s, best, out, trace_s


def phases(cfg, n_seeds: int, repeats: int, trace: str | None) -> dict:
    trainer = trainer_for(cfg)
    setup = trainer.setup
    ts = trainer.init(list(range(n_seeds)))
    keys = jax.vmap(jax.random.key)(jnp.arange(n_seeds))

    def per_run(fn):  # a phase of rpl_jax.train over the runs, axis bound as in train_runs_epoch; a key per run
        return lambda ts, k: vmap_runs(lambda s, kk: fn(setup, s, kk))(ts, k)

    collect_fn, updates_fn, eval_fn = per_run(collect), per_run(updates), per_run(evaluation)

    row = {"num_envs": cfg.train.num_envs, "num_eval_envs": cfg.train.eval.envs,
           "eval_chunks": setup.loop.eval_chunks, "seeds": n_seeds,
           "cycles_per_epoch": cfg.train.cycles_per_epoch, "updates_per_cycle": cfg.train.updates_per_cycle,
           "batch_size": cfg.algo.batch_size, "env_steps_per_epoch_per_seed": setup.steps_per_epoch}
    c, r, (ts_filled, _), tr = timed(collect_fn, ts, keys, repeats=repeats)
    row.update(collect_compile_s=c, collect_trace_s=tr, collect_s=r)
    ts = ts_filled  # a buffer with one episode per env, so the updates sample real data
    c, r, _, tr = timed(updates_fn, ts, keys, repeats=repeats)
    row.update(updates_compile_s=c, updates_trace_s=tr, updates_s=r, per_update_us=1e6 * r / cfg.train.updates_per_cycle)
    c, r, _, tr = timed(eval_fn, ts, keys, repeats=repeats)
    row.update(evaluate_compile_s=c, evaluate_trace_s=tr, evaluate_s=r)
    def epoch_fn(ts):  # trainer.epoch without the donation (the inputs are replayed)
        return train_runs_epoch(setup, ts)

    c, r, _, tr = timed(epoch_fn, ts, repeats=repeats)
    row.update(epoch_compile_s=c, epoch_trace_s=tr, epoch_s=r)
    row["epoch_estimate_s"] = cfg.train.cycles_per_epoch * (row["collect_s"] + row["updates_s"]) + row["evaluate_s"]
    est = row["epoch_estimate_s"]
    row["share"] = {"collect": cfg.train.cycles_per_epoch * row["collect_s"] / est,
                    "updates": cfg.train.cycles_per_epoch * row["updates_s"] / est,
                    "evaluate": row["evaluate_s"] / est}
    if trace:
        epoch = jax.jit(epoch_fn)
        jax.block_until_ready(epoch(ts))
        with jax.profiler.trace(trace):
            for _ in range(2):
                ts, m = epoch(ts)
            jax.block_until_ready(m)
        row["trace"] = trace
        row["trace_summary"] = trace_summary.summarise(trace, top=25)
    return row


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("config")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE")
    p.add_argument("--trace", default=None, help="folder for a JAX profiler trace of two epochs")
    p.add_argument("--out", default=None)
    args = p.parse_args()
    cfg = config_lib.load(args.config, list(args.set))
    row = phases(cfg, args.seeds, args.repeats, args.trace)
    print(json.dumps(row), flush=True)
    write_rows(args, [row], seeds=args.seeds)


if __name__ == "__main__":
    main()
