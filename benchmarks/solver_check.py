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

Prints one JSON line per setting. ScrewCap tasks add the episode's worst thread error
``|q_slide - pitch * q_hinge|`` (m), which the issue bounds by 1e-4.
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

    overrides = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep:
            p.error(f"--set wants KEY=VALUE, got {item!r}")
        overrides[key] = yaml.safe_load(value)
    # The setting under test: the task's own, or --set solver_iterations / ls_iterations.
    env0, ctrl = envs.make_with_controller(args.env, args.controller, **overrides)
    tested = (env0.cfg.solver_iterations, env0.cfg.ls_iterations)
    n = args.num_envs
    settings = [tested, tuple(args.converged)]
    built = [envs.make_with_controller(args.env, args.controller,
                                       **{**overrides, "solver_iterations": i, "ls_iterations": l})[0]
             for i, l in settings]  # both validated before anything compiles
    rows = []
    for (iters, ls), env in zip(settings, built):
        screw = hasattr(env, "_thread")

        def run(key, env=env, screw=screw):
            k_reset, k_noise = jax.random.split(key)
            state = jax.vmap(env.reset)(jax.random.split(k_reset, n))
            cstate = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), ctrl.init_state())
            pitch = state.info["params"]["pitch"] if screw else None

            def body(carry, k):
                state, cstate, ret = carry
                ka, kn = jax.random.split(k)
                a, cstate = jax.vmap(ctrl.step)(state.obs, cstate, jax.random.split(ka, n))
                a = jnp.clip(a + args.noise * jax.random.normal(kn, a.shape), -1.0, 1.0)
                state = jax.vmap(env.step)(state, a)
                err = (jnp.abs(state.data.qpos[:, env._slide_q] - pitch * state.data.qpos[:, env._hinge_q])
                       if screw else jnp.zeros((n,)))
                return (state, cstate, ret + state.reward), err

            (state, _, ret), err = jax.lax.scan(body, (state, cstate, jnp.zeros((n,))),
                                                jax.random.split(k_noise, env.episode_length))
            return state.metrics["is_success"], ret, err.max(axis=0)

        success, ret, err = (np.asarray(x) for x in jax.jit(run)(jax.random.PRNGKey(args.seed)))
        row = {"env": args.env, "controller": args.controller, "noise": args.noise, "num_envs": n,
               "solver_iterations": iters, "ls_iterations": ls,
               "success_rate": float(success.mean()), "success_se": float(success.std() / np.sqrt(n)),
               "return": float(ret.mean()), "return_se": float(ret.std() / np.sqrt(n))}
        if screw:  # sampled once per control step
            row["thread_error_max"] = float(err.max())
            row["thread_error_over_1e-4"] = float((err > 1e-4).mean())
        rows.append(row)
        print(json.dumps(row), flush=True)
    # The verdict: each statistic's gap in standard errors of the difference (same keys).
    a, b = rows
    gaps = {}
    for k in ("success_rate", "return"):
        se = math.hypot(a[k.split("_")[0] + "_se"], b[k.split("_")[0] + "_se"])
        gaps[k] = abs(a[k] - b[k]) / se if se > 0 else (0.0 if a[k] == b[k] else math.inf)
    ok = all(g <= 2.0 for g in gaps.values()) and a.get("thread_error_max", 0.0) < 1e-4
    print(json.dumps({"gap_in_se": gaps, "agrees": ok}), flush=True)


if __name__ == "__main__":
    main()
