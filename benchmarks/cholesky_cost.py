"""What MJX's solver internals cost the FetchPush physics: the batched Cholesky and the Newton loop.

  python benchmarks/cholesky_cost.py --env FetchPush --num-envs 4096 --raw-steps 20 --repeats 2 --out f.json
  python benchmarks/cholesky_cost.py --variants stock fixed fused+fixed ...

Each variant patches MJX while the physics is traced: "stock" (nothing), "fused"
(``fused_cholesky.py``'s entry-wise ``cho_factor`` / ``cho_solve`` in place of JAX's), "fixed"
(``fixed_newton.py``: the Newton ``while_loop`` as a scan of ``opt.iterations`` steps, no host
round trip per iteration), or both ("fused+fixed"). Measurements, one JSON row each:

- ``micro`` (stock and fused only): ``--calls`` chained factor + solve calls of ``num_envs`` random SPD ``nv x nv``
  matrices (``nv`` of the task's model) inside one jitted loop: microseconds per batched call,
  and the fusions (about the kernels) and instructions of one compiled pair on this backend.
- ``raw_full_solver``: ``env_throughput.py``'s raw physics with every solver iteration, the
  ceiling the training runs at (benchmarks/RESULTS.md, "Fetch physics throughput").
- ``env+controller``: ``env_throughput.py``'s controller episodes, with their success rate.

The patched rows record how many times the physics traced through the replacements
(``fused_calls_traced``, ``fixed_loops_traced``; a patched variant with none is an error: the
physics did not use them), and an ``agreement`` row per patched variant the largest difference
in ``qpos`` from stock after one control step from the same state. The library keeps stock
MJX; this says what is worth proposing to MJX (docs/performance.md, "Measured and
not kept" and "Not built, and what is known").
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import env_throughput  # noqa: E402
import envs  # noqa: E402
import fixed_newton  # noqa: E402
import fused_cholesky  # noqa: E402

VARIANTS = ("stock", "fused", "fixed", "fused+fixed")


def micro(n: int, batch: int, calls: int, repeats: int, variant: str) -> dict:
    mod = fused_cholesky if variant == "fused" else jax.scipy.linalg
    k1, k2 = jax.random.split(jax.random.PRNGKey(0))
    x = jax.random.normal(k1, (batch, n, n), jnp.float32)
    a = x @ jnp.swapaxes(x, -1, -2) / n + jnp.eye(n, dtype=jnp.float32)
    b = jax.random.normal(k2, (batch, n), jnp.float32)
    one = jax.vmap(lambda a, b: mod.cho_solve(mod.cho_factor(a), b))

    @jax.jit
    def run(a, b):
        # Each call's right-hand side depends on the last solution, so the calls stay chained.
        return jax.lax.fori_loop(0, calls, lambda _, v: one(a, b + 1e-3 * v), jnp.zeros_like(b))

    _, compile_s, best = env_throughput._time(run, a, b, repeats=repeats)
    # Kernels per pair on this backend: the fusions of one compiled vmapped pair.
    hlo = jax.jit(one).lower(a, b).compile().as_text()
    return {"kind": "micro", "variant": variant, "n": n, "num_envs": batch, "calls": calls,
            "us_per_call": 1e6 * best / calls, "compile_seconds": compile_s,
            "fusions_per_pair": hlo.count(" fusion("), "hlo_instructions_per_pair": sum(" = " in l for l in hlo.splitlines())}


def first_step_qpos(env, num_envs: int) -> np.ndarray:
    keys = jax.random.split(jax.random.PRNGKey(2), num_envs)
    d = jax.vmap(env.reset)(keys).data
    # A fixed push on every actuator, so that contacts and the full solver are exercised.
    d = d.replace(ctrl=jnp.full_like(d.ctrl, 0.5))
    step = env_throughput.control_step_fn(env, full_solver=True)
    return np.asarray(jax.jit(lambda d: step(d).qpos)(d))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="FetchPush")
    p.add_argument("--controller", default="imperfect")
    p.add_argument("--num-envs", type=int, default=4096)
    p.add_argument("--raw-steps", type=int, default=20)
    p.add_argument("--calls", type=int, default=200)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--variants", nargs="+", choices=VARIANTS, default=["stock", "fused", "fixed"],
                   help="stock is always measured first (the agreement rows compare with it)")
    p.add_argument("--out", default=None)
    args = p.parse_args()
    for name in ("num_envs", "raw_steps", "calls", "repeats"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be a positive integer, got {getattr(args, name)}")
    env, ctrl = envs.make_with_controller(args.env, args.controller)
    rows = []

    def emit(row):
        row.update(env=args.env, controller=args.controller)
        rows.append(row)
        print(json.dumps(row), flush=True)

    n = int(env.mjx_model.nv)
    qpos = {}
    for variant in ["stock"] + [v for v in dict.fromkeys(args.variants) if v != "stock"]:
        parts = variant.split("+")
        with contextlib.ExitStack() as stack:
            fused = stack.enter_context(fused_cholesky.patched()) if "fused" in parts else None
            fixed = stack.enter_context(fixed_newton.patched()) if "fixed" in parts else None
            if variant in ("stock", "fused"):
                emit(micro(n, args.num_envs, args.calls, args.repeats, variant))
            measured = [env_throughput.raw_physics(env, args.num_envs, args.raw_steps, args.repeats, full_solver=True),
                        env_throughput.env_controller(env, ctrl, args.num_envs, args.repeats)]
            qpos[variant] = first_step_qpos(env, args.num_envs)
        fused_traced = None if fused is None else fused["cho_factor"] + fused["cho_solve"]
        fixed_traced = None if fixed is None else fixed["while_loop"]
        if 0 in (fused_traced, fixed_traced):
            raise RuntimeError(f"the {variant} variant's physics never traced through its patch: nothing was measured")
        for row in measured:
            row.update(variant=variant, fused_calls_traced=fused_traced, fixed_loops_traced=fixed_traced)
            emit(row)
        if variant != "stock":
            diff = np.abs(qpos["stock"] - qpos[variant])
            emit({"kind": "agreement", "variant": variant, "num_envs": args.num_envs,
                  "max_abs_qpos_diff": float(diff.max()), "mean_abs_qpos_diff": float(diff.mean())})
    env_throughput.write_results(args.out, env_throughput.physics_meta(env), rows)

if __name__ == "__main__":
    main()
