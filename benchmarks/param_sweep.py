"""A controller's deployed task loss along one parameter, as JSON lines: where a tuner should go.

    JAX_PLATFORMS=cpu PYTHONPATH=. python benchmarks/param_sweep.py --env FetchPush \\
        --controller slippery --param push_gain --values 0.05,0.1,0.2,0.5 --episodes 128

For each value of ``--param`` (the others at the controller's defaults, or ``--params FILE``)
the deployed controller (hard gates, as ``rpl-jax rollout`` runs it) acts alone for
``--steps`` control steps in the same ``--episodes`` randomised episodes (common random
numbers), and the line gives the mean, median and 90th percentile of the final goal distance
(the loss ``rpl-jax tune`` descends) and the failure rate (final distance above the env's
success radius). The episodes of one value run as one vmapped call; values run one after
another (one compile), which also keeps each XLA CPU call small.
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp

import envs
from rpl_jax.commands.args import params_arg
from rpl_jax.controller_params import check_params, initial_phi, with_params
from rpl_jax.controller_tuning import episode_loss_fn


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", required=True)
    p.add_argument("--controller", required=True)
    p.add_argument("--param", required=True, help="the parameter to sweep")
    p.add_argument("--values", required=True, help="comma-separated values, each inside the parameter's range")
    p.add_argument("--params", default=None, help="YAML file (or inline mapping) of the other parameters (default: the controller's)")
    p.add_argument("--episodes", type=int, default=128)
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--seed", type=int, default=7)
    args = p.parse_args()
    if args.episodes < 1 or args.steps < 1:
        raise SystemExit(f"--episodes and --steps must be >= 1, got {args.episodes} and {args.steps}")
    env, ctrl = envs.make_with_controller(args.env, args.controller)
    radius = getattr(getattr(env.unwrapped, "cfg", None), "distance_threshold", None)
    if radius is None:
        raise SystemExit(f"--env {args.env}: no success radius (cfg.distance_threshold); the sweep needs a goal task")
    values = [float(v) for v in args.values.split(",")]
    if args.params:
        ctrl = with_params(ctrl, params_arg(args.params))
    for v in values:  # every value checked (name, range) before any compile
        check_params(ctrl, {args.param: v})
    phi0 = initial_phi(ctrl)
    one = episode_loss_fn(env, ctrl, args.steps, differentiable=False)
    keys = jax.random.split(jax.random.key(args.seed), args.episodes)
    run = jax.jit(lambda x: jax.vmap(lambda k: one({**phi0, args.param: x}, k))(keys))
    for v in values:
        t = time.time()
        d = run(jnp.float32(v))
        d.block_until_ready()  # fail below: not is_success's d < radius
        print(json.dumps({"env": args.env, "controller": args.controller, args.param: v, "episodes": args.episodes,
                          "mean_dist": float(d.mean()), "median_dist": float(jnp.median(d)),
                          "p90_dist": float(jnp.quantile(d, 0.9)), "fail": float(jnp.mean(d >= radius)),
                          "wall_s": round(time.time() - t, 2), "device": jax.devices()[0].platform}), flush=True)


if __name__ == "__main__":
    main()
