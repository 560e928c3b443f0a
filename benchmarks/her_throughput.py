"""HER sampling and update-step throughput on a filled FetchPush-shaped replay buffer.

  python benchmarks/her_throughput.py --buffer-sizes 1000000 2600000 10000000 \
      --batch-sizes 256 1024 4096 16384 65536 --update-batch-sizes 1024 4096 --out her.json

No physics runs: the buffer of the config's task (default
``configs/fetch_push/rpl_ddpg_her.yaml``, FetchPush) is filled with random transitions of the
stored shapes and dtypes (goals uniform in the Fetch goal box, so relabelled rewards are a
realistic mix of 0 and -1), every slot full length. Rows (one JSON line each):

- ``her_sample``: ``rpl_jax.her.sample`` (uniform slot and step, HER goal index, gather,
  relabel, reward recomputation) at each batch size and buffer size;
- ``her_sample_normalise``: the same plus the normalised learner inputs
  (``rpl_jax.train.to_batch``), at the update batch sizes;
- ``update``: one full ``rpl_jax.train.update`` (sample + normalise + the config's learner
  update, actor on, targets averaged as configured) at the update batch sizes, each update
  drawing its own batch;
- ``updates_cycle``: ``rpl_jax.train.updates``, a training cycle of ``--inner`` updates, whose
  batches are drawn ``sample_chunk`` updates at a time (the row says how many), per update.

``--trace DIR``: a JAX profiler trace of one more call of each update row (``DIR/update_B``,
``DIR/updates_cycle_B`` at batch B), summarised into the row (``trace_summary``: per device stream, the
kernel count and busy time; divide ``events`` by ``inner`` for kernels per update).

Each timed call is one jitted ``lax.scan`` of ``--inner`` iterations (as inside a training
cycle, so no per-call dispatch); every leaf of every batch is reduced into the carry so
nothing is dead code. Figures: best of ``--repeats`` calls after the compiling one;
``transitions_per_second`` = batch x iterations / seconds; ``compile_seconds`` = the first
call (trace + compile + one run).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import jax
import jax.numpy as jnp

import envs
from rpl_jax import config as config_lib
from rpl_jax import her
from rpl_jax import train as train_lib
from rpl_jax.commands.args import positive_int_arg
from rpl_jax.normalizer import update_stats

try:  # run as a script (benchmarks/ on sys.path) or as a module
    import trace_summary
except ImportError:  # pragma: no cover
    from benchmarks import trace_summary

GOAL_HALF_WIDTH = 0.15  # the Fetch goal box half-width (target_range)


def _time(fn, *args, repeats: int, feed=None):
    """(compile_s, best_s) of ``fn(*args)``; ``feed(out, args) -> args`` threads state."""
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    compile_s = time.perf_counter() - t0
    best = float("inf")
    for _ in range(repeats):
        if feed is not None:
            args = feed(out, args)
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return compile_s, best


def _tree_sum(tree) -> jax.Array:
    return sum(jnp.sum(x.astype(jnp.float32)) for x in jax.tree_util.tree_leaves(tree))


def fill_buffer(setup, state, key):
    """``state`` (a zeroed BufferState) with every slot full of random transitions."""
    centre = jnp.asarray(getattr(setup.env.unwrapped, "initial_gripper", jnp.zeros(3)), jnp.float32)
    with_paths, treedef = jax.tree_util.tree_flatten_with_path(state.data)
    names = [jax.tree_util.keystr(path) for path, _ in with_paths]
    del with_paths

    def make(key, leaves):
        out = []
        for i, (name, x) in enumerate(zip(names, leaves)):
            k = jax.random.fold_in(key, i)
            if "goal" in name and x.shape[-1:] == (3,):
                v = centre + jax.random.uniform(k, x.shape, jnp.float32, -GOAL_HALF_WIDTH, GOAL_HALF_WIDTH)
            elif "action" in name:
                v = jax.random.uniform(k, x.shape, jnp.float32, -1.0, 1.0)
            elif "reward" in name:
                v = -(jax.random.uniform(k, x.shape) < 0.9).astype(jnp.float32)
            elif "terminated" in name:
                v = jnp.zeros(x.shape, jnp.float32)
            else:
                v = jax.random.normal(k, x.shape, jnp.float32)
            out.append(v.astype(x.dtype))
        return out

    # The zeroed storage is donated: the random leaves take its place (no second copy).
    leaves = jax.jit(make, donate_argnums=1)(key, jax.tree_util.tree_leaves(state.data))
    cap = state.length.shape[0]
    return state.replace(
        data=jax.tree_util.tree_unflatten(treedef, leaves),
        length=jnp.full((cap,), setup.buffer.episode_length, jnp.int32),
        pos=jnp.zeros((), jnp.int32),
        size=jnp.asarray(cap, jnp.int32),
    )


def fill_norm(setup, norm, data):
    """Normaliser statistics from (up to) the first 4,096 stored episodes."""
    n = min(4096, jax.tree_util.tree_leaves(data)[0].shape[0])
    head = jax.tree_util.tree_map(lambda x: x[:n], data)
    if setup.goal:
        goals = jnp.concatenate([head["obs"]["desired_goal"], head["next_obs"]["achieved_goal"]], axis=0)
        return {"observation": update_stats(norm["observation"], head["obs"]["observation"]),
                "goal": update_stats(norm["goal"], goals)}
    return {"obs": update_stats(norm["obs"], head["obs"])}


def sampler(setup, batch: int, normalise: bool):
    """jit(buffer_state, ts, key) -> scalar: ``inner`` HER samples (optionally normalised)."""
    loop = setup.loop

    def one(ts, k):
        if setup.goal and loop.her_strategy != "none":
            tr, _ = her.sample(setup.buffer, ts.buffer, k, batch, strategy=loop.her_strategy, p=ts.hp.her_p,
                               compute_reward=setup.env.compute_reward, goal_free=setup.env.unwrapped.goal_free_reward)
        else:
            tr = setup.buffer.sample(ts.buffer, k, batch)
        if normalise:
            b = train_lib.to_batch(setup, ts, tr)
            return _tree_sum((b.x, b.next_x, b.action, b.reward, b.terminated))
        return _tree_sum(tr)

    return one


def bench_sample(setup, ts, batch: int, inner: int, repeats: int, normalise: bool) -> dict:
    one = sampler(setup, batch, normalise)

    @jax.jit
    def run(ts, key):
        def body(acc, k):
            return acc + one(ts, k), None

        return jax.lax.scan(body, jnp.zeros((), jnp.float32), jax.random.split(key, inner))[0]

    keys = iter(jax.random.split(jax.random.key(1), repeats + 1))
    compile_s, best = _time(run, ts, next(keys), repeats=repeats, feed=lambda _out, a: (a[0], next(keys)))
    return {"seconds": best, "per_iteration_us": best / inner * 1e6, "transitions_per_second": batch * inner / best,
            "compile_seconds": compile_s}


def traced(run, args, trace: str | None) -> dict:
    """``{"trace_summary": ...}`` of one more (compiled) call of ``run(*args)`` under the
    profiler, written to ``trace``; ``{}`` without a folder."""
    if not trace:
        return {}
    with jax.profiler.trace(trace):
        jax.block_until_ready(run(*args))
    return {"trace": trace, "trace_summary": trace_summary.summarise(trace, top=40)}


def bench_update(setup, ts, inner: int, repeats: int, trace: str | None = None) -> dict:
    @jax.jit
    def run(algo, ts, key):
        def body(algo, k):
            algo, metrics = train_lib.update(setup, ts.replace(algo=algo), k)
            return algo, metrics["skipped_updates"]

        algo, skipped = jax.lax.scan(body, algo, jax.random.split(key, inner))
        return algo, jnp.sum(skipped)

    keys = iter(jax.random.split(jax.random.key(2), repeats + 1))
    state = {"skipped": 0.0}

    def feed(out, args):
        state["skipped"] = float(out[1])
        return out[0], args[1], next(keys)

    compile_s, best = _time(run, ts.algo, ts, next(keys), repeats=repeats, feed=feed)
    return {**update_rates(setup, best, inner, compile_s), "skipped_updates_last_call": state["skipped"],
            **traced(run, (ts.algo, ts, jax.random.key(5)), trace)}


def update_rates(setup, seconds: float, updates: int, compile_s: float) -> dict:
    """The rate fields of an update row: ``updates`` updates of the config's batch in ``seconds``."""
    return {"seconds": seconds, "per_iteration_us": seconds / updates * 1e6, "updates_per_second": updates / seconds,
            "transitions_per_second": setup.loop.batch_size * updates / seconds, "compile_seconds": compile_s}


def bench_cycle(setup, ts, repeats: int, trace: str | None = None) -> dict:
    """``train.updates`` (one cycle of ``train.updates_per_cycle`` updates, chunked draws)."""
    run = jax.jit(lambda algo, ts, key: train_lib.updates(setup, ts.replace(algo=algo), key))
    keys = iter(jax.random.split(jax.random.key(2), repeats + 1))
    compile_s, best = _time(run, ts.algo, ts, next(keys), repeats=repeats,
                            feed=lambda out, args: (out[0], args[1], next(keys)))
    return {**update_rates(setup, best, setup.loop.updates_per_cycle, compile_s),
            "sample_chunk": train_lib.sample_chunk(setup), **traced(run, (ts.algo, ts, jax.random.key(5)), trace)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default="configs/fetch_push/rpl_ddpg_her.yaml")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="config overrides")
    p.add_argument("--buffer-sizes", type=positive_int_arg, nargs="+", default=[1_000_000, 2_600_000, 10_000_000],
                   help="replay capacities in transitions (train.buffer_size)")
    p.add_argument("--batch-sizes", type=positive_int_arg, nargs="+",
                   default=[256, 1024, 4096, 16384, 65536], help="her.sample batch sizes")
    p.add_argument("--update-batch-sizes", type=positive_int_arg, nargs="+", default=[1024, 4096],
                   help="batch sizes of the normalised-sample and full-update rows")
    p.add_argument("--update-buffer-size", type=positive_int_arg, default=None,
                   help="buffer of the update rows (default: the config's train.buffer_size)")
    p.add_argument("--inner", type=positive_int_arg, default=100, help="iterations per timed call (one lax.scan)")
    p.add_argument("--repeats", type=positive_int_arg, default=3)
    p.add_argument("--skip-update", action="store_true", help="HER sampling rows only")
    p.add_argument("--trace", default=None, help="folder for profiler traces of the update rows")
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)

    base = config_lib.load(args.config, list(args.set))
    env, ctrl = envs.make_with_controller(base.env.name, base.env.controller, **base.env.overrides)
    ctrl = ctrl if base.algo.residual else None
    T = env.episode_length
    too_small = [n for n in args.buffer_sizes + ([args.update_buffer_size] if args.update_buffer_size else []) if n < T]
    if too_small:
        p.error(f"buffer sizes {too_small} hold no episode of T={T} steps")
    update_buffer = args.update_buffer_size or base.train.buffer_size

    def trainer_state(buffer_size: int, batch_size: int | None = None):
        sets = list(args.set) + [f"train.buffer_size={buffer_size}", "train.num_envs=1", "train.eval.envs=1",
                                 f"train.updates_per_cycle={args.inner}"]
        if batch_size is not None:
            sets.append(f"algo.batch_size={batch_size}")
        cfg = config_lib.load(args.config, sets)
        return train_lib.make_setup(cfg, env, ctrl)

    rows = []

    def sub_trace(kind: str, batch: int) -> str | None:
        return os.path.join(args.trace, f"{kind}_{batch}") if args.trace else None

    def emit(row):
        row.update(config=args.config, strategy=base.train.her.strategy)
        rows.append(row)
        print(json.dumps(row), flush=True)

    def filled(setup):
        ts = jax.jit(lambda k: train_lib.init_train_state(setup, k, config_lib.hparams(base, env.action_size)))(
            jax.random.key(0))
        t0 = time.perf_counter()
        buf = jax.block_until_ready(fill_buffer(setup, ts.buffer, jax.random.key(3)))
        fill_s = time.perf_counter() - t0
        ts = ts.replace(buffer=buf, norm=fill_norm(setup, ts.norm, buf.data),
                        gate=ts.gate.replace(actor_on=jnp.asarray(True)))
        return ts, fill_s

    sizes = sorted(set(args.buffer_sizes) | ({update_buffer} if not args.skip_update else set()))
    for n in sizes:
        setup = trainer_state(n)
        ts, fill_s = filled(setup)
        info = {"buffer_transitions": setup.buffer.capacity * T, "buffer_episodes": setup.buffer.capacity,
                "buffer_bytes": setup.buffer.nbytes(train_lib.example_step(setup)), "fill_seconds": fill_s}
        if n in args.buffer_sizes:
            for b in args.batch_sizes:
                emit({"kind": "her_sample", "batch_size": b, "inner": args.inner, **info,
                      **bench_sample(setup, ts, b, args.inner, args.repeats, normalise=False)})
        if n == update_buffer and not args.skip_update:
            for b in args.update_batch_sizes:
                s_b = trainer_state(n, b)
                emit({"kind": "her_sample_normalise", "batch_size": b, "inner": args.inner, **info,
                      **bench_sample(s_b, ts, b, args.inner, args.repeats, normalise=True)})
                emit({"kind": "update", "algo": base.algo.name, "batch_size": b, "inner": args.inner,
                      "target_update": s_b.loop.target_update, **info,
                      **bench_update(s_b, ts, args.inner, args.repeats, sub_trace("update", b))})
                emit({"kind": "updates_cycle", "algo": base.algo.name, "batch_size": b, "inner": args.inner,
                      "target_update": s_b.loop.target_update, **info,
                      **bench_cycle(s_b, ts, args.repeats, sub_trace("updates_cycle", b))})
        del ts
    import mujoco

    meta = {"device": str(jax.devices()[0].device_kind), "platform": jax.devices()[0].platform,
            "jax": jax.__version__, "mujoco": mujoco.__version__, "python": platform.python_version(),
            "config": args.config, "set": args.set, "env": base.env.name, "episode_length": T,
            "her_strategy": base.train.her.strategy, "her_k": base.train.her.k, "argv": sys.argv[1:]}
    print(json.dumps(meta))
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"meta": meta, "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
