"""Cold compile time of one training epoch under several XLA flag sets, one fresh process each.

  python benchmarks/compile_flags.py configs/fetch_push/rpl_ddpg_her.yaml --seeds 5 \\
      --flags= --flags="--xla_gpu_autotune_level=0" --out f.json

XLA reads ``XLA_FLAGS`` once, when JAX starts, so each flag set runs this script again in a child
process (``--child``) with the flags appended to the caller's ``XLA_FLAGS`` and JAX's
persistent compilation cache off: every compile is cold. The child builds the trainer as
``rpl-jax train`` does, times the whole epoch (seeds vmapped) as ``epoch_breakdown.py`` does
(``trace_s``; ``compile_s`` is trace + lower + XLA compile, ``xla_s`` the part after tracing)
and runs the compiled epoch ``--repeats`` times from the same state (``epoch_s``: the best).
``state_sha256`` hashes every leaf of the state after the first run: equal hashes mean the
flags changed nothing the epoch computes (a GPU may differ run to run in its atomics anyway).
A flag set XLA does not know fails its child; the row keeps the child's last stderr lines.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def state_hash(tree) -> str:
    import jax
    import numpy as np

    from rpl_jax import checkpoint

    h = hashlib.sha256()
    for x in jax.tree_util.tree_leaves(checkpoint.to_host(tree)):  # host copies, PRNG keys as key data
        h.update(np.ascontiguousarray(x).tobytes())
    return h.hexdigest()


def child(args) -> dict:
    import jax

    from epoch_breakdown import timed
    from rpl_jax import config as config_lib
    from rpl_jax.train import train_runs_epoch
    from train_throughput import trainer_for

    cfg = config_lib.load(args.config, list(args.set))
    trainer = trainer_for(cfg)
    ts = trainer.init(list(range(args.seeds)))
    compile_s, epoch_s, (new_ts, _), trace_s = timed(lambda s: train_runs_epoch(trainer.setup, s), ts,
                                                     repeats=args.repeats)
    return {"trace_s": trace_s, "compile_s": compile_s, "xla_s": compile_s - trace_s, "epoch_s": epoch_s,
            "state_sha256": state_hash(new_ts), "device": str(jax.devices()[0].device_kind)}


CALLER_ENV = dict(os.environ)  # the children's environment; the parent itself keeps JAX on the CPU


def run_child(args, flags: str) -> dict:
    env = dict(CALLER_ENV, JAX_ENABLE_COMPILATION_CACHE="false",
               XLA_FLAGS=" ".join(f for f in (CALLER_ENV.get("XLA_FLAGS", ""), flags) if f))
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (HERE, os.path.dirname(HERE), env.get("PYTHONPATH")) if p)
    cmd = [sys.executable, os.path.abspath(__file__), args.config, "--child", "--seeds", str(args.seeds),
           "--repeats", str(args.repeats), "--set", *args.set]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    row = {"flags": flags, "xla_flags": env["XLA_FLAGS"], "ok": done.returncode == 0}
    if row["ok"]:
        row.update(json.loads(done.stdout.strip().splitlines()[-1]))
    else:
        row["error"] = "\n".join(done.stderr.strip().splitlines()[-5:])
    return row


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("config")
    p.add_argument("--flags", action="append", default=None, metavar="XLA_FLAGS",
                   help='one flag set, as one string; repeat to compare several. Write it --flags="--xla_..." '
                        '(argparse reads a separate value that starts with -- as an option); --flags= is XLA\'s '
                        'defaults (or the caller\'s XLA_FLAGS), the only set when none is given')
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE")
    p.add_argument("--out", default=None)
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.seeds < 1 or args.repeats < 1:
        p.error(f"--seeds and --repeats must be at least 1, got {args.seeds} and {args.repeats}")
    if args.child:
        print(json.dumps(child(args)), flush=True)
        return
    # The parent must not start JAX on the accelerator: it would hold the memory the children need.
    os.environ["JAX_PLATFORMS"] = "cpu"
    import platform

    import jax
    import mujoco

    from rpl_jax import config as config_lib

    config_lib.load(args.config, list(args.set))  # a bad config fails here, before any child compiles
    meta = {"jax": jax.__version__, "mujoco": mujoco.__version__, "python": platform.python_version(),
            "config": args.config, "set": args.set, "seeds": args.seeds, "repeats": args.repeats}
    rows = []
    for flags in args.flags or [""]:
        rows.append(run_child(args, flags))
        print(json.dumps(rows[-1]), flush=True)
        if args.out:  # after each child, so a job cut short keeps what it measured
            with open(args.out, "w") as f:
                json.dump({"meta": dict(meta, device=rows[0].get("device")), "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
