"""Env throughput against num_envs: raw MJX physics (the ceiling) and env + controller.

  python benchmarks/env_throughput.py --env FetchPush --num-envs 1024 4096 --out push.json

``raw``: the task's MJX model stepped ``n_substeps`` times per control step with zero
control, vmapped, no task logic, from one reset state copied to every env (the ceiling).
``raw_full_solver``: the same with ``opt.tolerance`` 0, so every substep runs all
``solver_iterations`` Newton iterations and every line search all ``ls_iterations``. MJX's
solver stops early once it has converged, and a scene at rest converges almost at once, while
a controller pushing the object keeps it near its full count (vmapped, the loop runs until the
slowest env converges): ``raw`` is a ceiling for less solver work than the task does, and
``raw_full_solver`` one for at least as much (docs/performance.md, "What it costs, and why").
``env+controller``: ``VecEnv.step`` with the baseline controller's actions (observation,
reward, auto-reset included). Figures are control steps per second (one control step =
``n_substeps`` physics steps).
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

import envs
from envs.env import VecEnv
from rpl_jax.rollout import controller_policy, make_episode_fn


def _time(fn, *args, repeats: int):
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    compile_s = time.perf_counter() - t0
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return out, compile_s, best


def control_step_fn(env, full_solver: bool = False):
    """``d -> d``: one control step of env-batched MJX data, ``n_substeps`` vmapped ``mjx.step``
    calls of the task's model; ``full_solver``: with ``opt.tolerance`` 0, so every solver
    iteration runs (docs/performance.md, "What it costs, and why")."""
    from envs.mjx_quiet import mjx

    model = env.mjx_model
    if full_solver:
        model = model.replace(opt=model.opt.replace(tolerance=0.0))
    n_sub = env.cfg.n_substeps
    return lambda d: jax.lax.fori_loop(0, n_sub, lambda _, x: jax.vmap(mjx.step, in_axes=(None, 0))(model, x), d)


def raw_physics(env, num_envs: int, steps: int, repeats: int, full_solver: bool = False) -> dict:
    d0 = env.reset(jax.random.PRNGKey(0)).data
    batch = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (num_envs,) + x.shape), d0)
    control_step = control_step_fn(env, full_solver)

    @jax.jit
    def run(d):
        return jax.lax.scan(lambda d, _: (control_step(d), ()), d, None, length=steps)[0].qpos

    _, compile_s, best = _time(run, batch, repeats=repeats)
    return {"kind": "raw_full_solver" if full_solver else "raw", "num_envs": num_envs,
            "steps_per_second": num_envs * steps / best,
            "compile_seconds": compile_s, "seconds": best, "steps": steps}


def env_controller(env, ctrl, num_envs: int, repeats: int) -> dict:
    venv = VecEnv(env, num_envs)
    policy, s0 = controller_policy(ctrl)
    fn = make_episode_fn(venv, policy, s0)
    out, compile_s, best = _time(fn, jax.random.PRNGKey(1), repeats=repeats)
    steps = venv.episode_length
    return {"kind": "env+controller", "num_envs": num_envs, "steps_per_second": num_envs * steps / best,
            "compile_seconds": compile_s, "seconds": best, "steps": steps,
            "success_rate": float(np.mean(out["success"]))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="FetchPush")
    p.add_argument("--controller", default="imperfect")
    p.add_argument("--num-envs", type=int, nargs="+", default=[1024, 4096, 16384, 65536])
    p.add_argument("--raw-steps", type=int, default=50)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="task overrides (YAML values)")
    p.add_argument("--out", default=None)
    args = p.parse_args()
    import yaml

    overrides = {k: yaml.safe_load(v) for k, v in (s.split("=", 1) for s in args.set)}
    env, ctrl = envs.make_with_controller(args.env, args.controller, **overrides)
    rows = []
    for n in args.num_envs:
        measured = (raw_physics(env, n, args.raw_steps, args.repeats),
                    raw_physics(env, n, args.raw_steps, args.repeats, full_solver=True),
                    env_controller(env, ctrl, n, args.repeats))
        for row in measured:
            row.update(env=args.env, controller=args.controller, overrides=overrides)
            rows.append(row)
            print(json.dumps(row), flush=True)
    write_results(args.out, physics_meta(env), rows)


PHYSICS_KEYS = ("n_substeps", "timestep", "solver_iterations", "ls_iterations")


def physics_settings(env) -> dict | None:
    """The task's solver settings (``PHYSICS_KEYS`` of its ``cfg``; None for a task without
    them), which ``benchmarks/report.py`` matches training rows to ceilings by."""
    cfg = getattr(env, "cfg", None)
    found = {k: getattr(cfg, k) for k in PHYSICS_KEYS if hasattr(cfg, k)}
    return found or None


def physics_meta(env) -> dict:
    """The device, versions and solver settings a physics figure is measured under."""
    import mujoco

    return {"device": str(jax.devices()[0].device_kind), "platform": jax.devices()[0].platform,
            "jax": jax.__version__, "mujoco": mujoco.__version__, "python": platform.python_version(),
            "nv": int(env.mjx_model.nv), **physics_settings(env)}


def write_results(out: str | None, meta: dict, rows: list) -> None:
    """``{"meta", "rows"}`` to ``out`` (if given); the meta line to stdout."""
    if out:
        with open(out, "w") as f:
            json.dump({"meta": meta, "rows": rows}, f, indent=1)
    print(json.dumps(meta))


if __name__ == "__main__":
    main()
