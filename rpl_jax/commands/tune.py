"""``rpl-jax tune``: gradient tuning of a controller's parameters through the simulator.

    rpl-jax tune --env FetchPush --controller imperfect --episodes 16 --steps 50 --iters 20 \\
        --lr 0.01 [--params push_gain,standoff] [--estimator smoothed --sigma 0.05 --pairs 4] \\
        [--out params.yaml]

``--estimator analytic`` (default) differentiates the rollout (forward mode, sigmoid-gated
controller); ``smoothed`` estimates the gradient of the Gaussian-smoothed loss from antithetic
parameter perturbations of the deployed controller, for losses that are rough through contact.

Prints one JSON line per iteration (loss before the step, parameters after it) and a final
JSON summary; ``--out`` writes the tuned ``{name: value}`` as YAML, ready for
``env.controller_params`` of a training config. See :mod:`rpl_jax.controller_tuning`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from rpl_jax.commands.args import positive_int_arg, positive_float_arg
from rpl_jax.paths import check_out_file


def add_tune_parser(subparsers) -> argparse.ArgumentParser:
    """Adds ``tune`` to an ``argparse`` sub-parser group."""
    p = subparsers.add_parser("tune", help="tune a controller's parameters by gradients through the simulator")
    p.add_argument("--env", required=True, help="task name (see `rpl-jax envs`)")
    p.add_argument("--controller", required=True, help="baseline controller of the task")
    p.add_argument("--episodes", type=positive_int_arg, default=16, help="randomised episodes per gradient estimate (default 16)")
    p.add_argument("--steps", type=positive_int_arg, default=50, help="control steps per episode")
    p.add_argument("--iters", type=positive_int_arg, default=20, help="Adam iterations")
    p.add_argument("--lr", type=positive_float_arg, default=0.01, help="Adam step size, a share of each parameter's range")
    p.add_argument("--params", default=None, help="comma-separated parameters to tune (default: all tunable)")
    p.add_argument("--estimator", choices=("analytic", "smoothed"), default="analytic",
                   help="analytic: forward-mode gradient through MJX; smoothed: antithetic perturbations")
    p.add_argument("--sigma", type=positive_float_arg, default=None,
                   help="smoothed: perturbation scale, a share of each parameter's range, at most 0.5 (default 0.05)")
    p.add_argument("--pairs", type=positive_int_arg, default=None,
                   help="smoothed: antithetic pairs per gradient (default 4)")
    p.add_argument("--seed", type=int, default=0, help="PRNG seed of the episodes (default 0)")
    p.add_argument("--out", default=None, help="write the tuned parameters as YAML")
    p.set_defaults(func=run_tune)
    return p


def run_tune(args) -> int:
    import envs
    from rpl_jax.controller_params import check_params

    if args.estimator != "smoothed" and (args.sigma is not None or args.pairs is not None):
        raise ValueError("--sigma and --pairs set the smoothed estimator: add --estimator smoothed")
    sigma = 0.05 if args.sigma is None else args.sigma
    pairs = 4 if args.pairs is None else args.pairs
    if sigma > 0.5:
        raise ValueError(f"--sigma must be at most 0.5 (a share of each parameter's range), got {sigma!r}")
    if args.out:
        check_out_file(args.out)  # before the tuning, which may take minutes
    env, ctrl = envs.make_with_controller(args.env, args.controller)
    names = sorted(ctrl.ranges) if args.params is None else [n.strip() for n in args.params.split(",")]
    check_params(ctrl, {n: ctrl.params.get(n) for n in names})  # unknown names, with a did-you-mean
    names = list(dict.fromkeys(names))  # a name given twice is tuned once

    import jax

    from rpl_jax import config as config_lib
    from rpl_jax.controller_tuning import smoothed_value_and_grad_fn, tune, value_and_grad_fn

    if args.estimator == "smoothed":
        grad_fn = smoothed_value_and_grad_fn(env, ctrl, args.steps, names, sigma=sigma, pairs=pairs)
    else:
        grad_fn = value_and_grad_fn(env, ctrl, args.steps, names)

    def log(i, loss, phi):
        print(json.dumps({"iter": i, "loss": loss, **{k: phi[k] for k in names}}), flush=True)

    phi, history = tune(grad_fn, ctrl, episodes=args.episodes, iters=args.iters, lr=args.lr,
                        key=jax.random.key(args.seed), log=log)
    tuned = {k: phi[k] for k in names}
    before, after = success_rates(env, ctrl, [{k: ctrl.params[k] for k in names}, tuned], args.seed)
    at_bound = bounds_reached(ctrl, tuned)
    print(json.dumps({"env": args.env, "controller": args.controller, "estimator": args.estimator, "first_loss": history[0],
                      "last_loss": history[-1], "params": tuned, "success_before": before, "success_after": after,
                      "at_bound": at_bound, "device": jax.devices()[0].platform}))
    for k in names:
        lo, hi = ctrl.ranges[k]
        note = f"  (at its {at_bound[k]} bound)" if k in at_bound else ""
        print(f"{k}: {float(ctrl.params[k]):.4g} -> {tuned[k]:.4g} in [{lo:g}, {hi:g}]{note}", file=sys.stderr)
    print(f"success over {SUCCESS_EPISODES} episodes: {before:.3f} at the defaults, {after:.3f} tuned", file=sys.stderr)
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as f:
            f.write(config_lib.safe_dump(tuned, sort_keys=True))
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


SUCCESS_EPISODES = 256  # episodes of the success figure before and after tuning


def success_rates(env, ctrl, params: list[dict], seed: int) -> list[float]:
    """The controller's success over the same :data:`SUCCESS_EPISODES` episodes for each of
    ``params`` (one compiled program: the parameters are its input)."""
    import jax
    import jax.numpy as jnp

    from envs.env import VecEnv
    from rpl_jax.rollout import evaluate_episodes, make_episode_fn

    venv = VecEnv(env, 64)
    base = {k: jnp.asarray(v, jnp.float32) for k, v in ctrl.params.items() if k in params[0]}
    run = make_episode_fn(venv, lambda p, obs, s, k: ctrl.step(obs, s, k, params={**ctrl.params, **p}),
                          ctrl.init_state(), takes_params=True)
    out = []
    for values in params:
        p = {k: jnp.asarray(values[k], base[k].dtype) for k in base}
        out.append(evaluate_episodes(venv, None, None, SUCCESS_EPISODES, jax.random.key(seed), episode_fn=run,
                                     params=p)["success_rate"])
    return out


def bounds_reached(ctrl, values: dict) -> dict[str, str]:
    """``{name: "lower" | "upper"}`` for each tuned value within 1e-6 of its range's width of
    a bound: the tuning stopped there, and the best value may lie outside the range."""
    out = {}
    for k, v in values.items():
        lo, hi = ctrl.ranges[k]
        tol = 1e-6 * (hi - lo)
        if v <= lo + tol:
            out[k] = "lower"
        elif v >= hi - tol:
            out[k] = "upper"
    return out
