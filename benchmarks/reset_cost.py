"""What VecEnv's auto-reset costs when training runs are vmapped (the seeds of ``rpl-jax train``).

  python benchmarks/reset_cost.py --env FetchPush --runs 5 --num-envs 2048 --repeats 2 --out f.json

The auto-reset is a ``lax.cond`` on "some env ended" (``envs.env``). Vmapped over runs
without an axis name, that predicate is batched and the cond becomes a select: every env is
reset at every control step and the fresh state thrown away where no episode ended. Under
``envs.env.RUN_AXIS`` (what ``rpl_jax.train`` binds) the predicate is taken
over all runs and the cond stays a cond. One JSON row per variant, the baseline controller's
whole episodes (``rpl_jax.rollout.make_episode_fn``) in each:

- ``one_batch``: ``runs x num_envs`` envs in one VecEnv, not vmapped (a real cond);
- ``runs_select``: ``runs`` VecEnvs of ``num_envs`` under a plain ``jax.vmap``;
- ``runs_cond``: the same under ``jax.vmap(..., axis_name=RUN_AXIS)``.

Figures are control steps per second over all envs, with each variant's compile time and
controller success (the two runs variants must agree: the same keys, the same episodes).
"""

from __future__ import annotations

import argparse
import os
import sys

import jax
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import env_throughput  # noqa: E402
import envs  # noqa: E402
from envs.env import RUN_AXIS, VecEnv  # noqa: E402
from rpl_jax.rollout import controller_policy, make_episode_fn  # noqa: E402


def measure(env, ctrl, runs: int, num_envs: int, repeats: int) -> list[dict]:
    policy, s0 = controller_policy(ctrl)
    keys = jax.random.split(jax.random.PRNGKey(1), runs)
    per_run = make_episode_fn(VecEnv(env, num_envs), policy, s0)
    variants = {
        "one_batch": (make_episode_fn(VecEnv(env, runs * num_envs), policy, s0), jax.random.PRNGKey(1)),
        "runs_select": (jax.jit(jax.vmap(per_run)), keys),
        "runs_cond": (jax.jit(jax.vmap(per_run, axis_name=RUN_AXIS)), keys),
    }
    rows = []
    for kind, (fn, arg) in variants.items():
        out, compile_s, best = env_throughput._time(fn, arg, repeats=repeats)
        steps = env.episode_length
        rows.append({"kind": kind, "runs": runs, "num_envs": num_envs,
                     "steps_per_second": runs * num_envs * steps / best, "seconds": best,
                     "compile_seconds": compile_s, "success_rate": float(np.mean(out["success"]))})
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="FetchPush")
    p.add_argument("--controller", default="imperfect")
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--num-envs", type=int, default=2048, help="envs per run")
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--out", default=None)
    args = p.parse_args()
    for name in ("runs", "num_envs", "repeats"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be a positive integer, got {getattr(args, name)}")
    env, ctrl = envs.make_with_controller(args.env, args.controller)
    rows = measure(env, ctrl, args.runs, args.num_envs, args.repeats)
    for row in rows:
        row.update(env=args.env, controller=args.controller)
        print(row, flush=True)
    env_throughput.write_results(args.out, env_throughput.physics_meta(env), rows)


if __name__ == "__main__":
    main()
