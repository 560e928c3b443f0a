"""Does a task's solver setting converge? Its controller's episodes against a converged solve.

For each task, the baseline controller plus Gaussian action noise (exploration-like jumps)
runs one batch of episodes twice with the same keys: at the task's own ``solver_iterations``
/ ``ls_iterations`` and at a converged setting (``--converged``, default 50 / 50). A setting
that does not converge shows as a gap in success rate or return. Contact-rich episodes
diverge chaotically even when both solves converge, so compare the batch statistics, not the
trajectories. The last line is the verdict: each gap in standard errors of the difference,
and ``agrees`` (every gap <= 2, and for the screw a thread error < 1e-4 m). One batch is a
coarse test: it finds failures as gross as the screw's at 8 line-search iterations, not
small biases. ``--set solver_iterations=I --set ls_iterations=L`` tests another setting.

    JAX_PLATFORMS=cpu python benchmarks/solver_check.py --env FetchPush --controller imperfect \
        --num-envs 128 --noise 0.3 [--set KEY=VALUE ...]

Prints one JSON line per setting. Tasks that report a ``thread_error`` metric (the screw
caps: the episode's worst ``|q_slide - pitch * q_hinge|``, m, which should stay under
1e-4) add its maximum and the share of episodes over 1e-4.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env", required=True)
    p.add_argument("--controller", required=True)
    p.add_argument("--num-envs", type=int, default=128)
    p.add_argument("--noise", type=float, default=0.3, help="std of the Gaussian action noise")
    p.add_argument("--converged", type=int, nargs=2, default=(50, 50), metavar=("ITERS", "LS_ITERS"))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="task override")
    args = p.parse_args(argv)
    if args.num_envs <= 0 or args.noise < 0:
        p.error(f"--num-envs must be > 0 and --noise >= 0, got {args.num_envs} and {args.noise}")
    if min(args.converged) <= 0:
        p.error(f"--converged wants two positive iteration counts, got {list(args.converged)}")

    import jax
    import jax.numpy as jnp
    import numpy as np
    import yaml

    import envs
    from envs.env import VecEnv
    from rpl_jax.rollout import make_episode_fn

    overrides = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep:
            p.error(f"--set wants KEY=VALUE, got {item!r}")
        overrides[key] = yaml.safe_load(value)
    # The setting under test: the task's own, or --set solver_iterations / ls_iterations.
    # Both envs are built (and validated) before anything compiles.
    env, ctrl = envs.make_with_controller(args.env, args.controller, **overrides)
    iters, ls = args.converged
    converged = envs.make_with_controller(args.env, args.controller,
                                          **{**overrides, "solver_iterations": iters, "ls_iterations": ls})[0]
    n = args.num_envs

    def noisy(obs, cstate, key):  # the controller plus exploration-like Gaussian jumps
        k_ctrl, k_noise = jax.random.split(key)
        a, cstate = ctrl.step(obs, cstate, k_ctrl)
        return jnp.clip(a + args.noise * jax.random.normal(k_noise, a.shape), -1.0, 1.0), cstate

    rows = []
    for env in (env, converged):
        iters, ls = env.cfg.solver_iterations, env.cfg.ls_iterations
        run = make_episode_fn(VecEnv(env, n), noisy, ctrl.init_state())
        out = {k: np.asarray(v) for k, v in run(jax.random.PRNGKey(args.seed)).items()}
        success, ret = out["success"], out["return"]
        row = {"env": args.env, "controller": args.controller, "noise": args.noise, "num_envs": n,
               "solver_iterations": iters, "ls_iterations": ls,
               "success_rate": float(success.mean()), "success_se": float(success.std() / np.sqrt(n)),
               "return": float(ret.mean()), "return_se": float(ret.std() / np.sqrt(n))}
        if "final_thread_error" in out:  # the screw tasks' running max, per control step
            err = out["final_thread_error"]
            row["thread_error_max"] = float(err.max())
            row["thread_error_over_1e-4"] = float((err > 1e-4).mean())
        rows.append(row)
        print(json.dumps(row), flush=True)
    # The verdict: each statistic's gap in standard errors of the difference (same keys).
    a, b = rows
    gaps = {}
    for k, k_se in (("success_rate", "success_se"), ("return", "return_se")):
        se = math.hypot(a[k_se], b[k_se])
        gaps[k] = abs(a[k] - b[k]) / se if se > 0 else (0.0 if a[k] == b[k] else math.inf)
    ok = all(g <= 2.0 for g in gaps.values()) and a.get("thread_error_max", 0.0) < 1e-4
    print(json.dumps({"gap_in_se": gaps, "agrees": ok}), flush=True)


if __name__ == "__main__":
    main()
