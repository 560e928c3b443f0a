"""Chen, Dai and Kövecses' figure 2b/2c for our pusher: translation and rotation error over time.

  python benchmarks/plot_pusher_tracking.py --env PusherPolicy1 --angle 25 --episodes 8 \
      [--controller baseline --controller feedback] [--policy RUN_DIR ...] --out benchmarks/pusher_tracking

One curve per controller alone (``--controller``, repeatable; default the baseline) and per
trained run (``--policy``: a run directory, whose exported seeds are pooled, or one
``policy/seed_<s>`` directory; the residual acts on top of the controller it was trained
with). Median and standard error over episodes; episodes differ only in the reset key, the
final angle is fixed. Prints each curve's final errors (median over its episodes) as JSON.
"""

from __future__ import annotations

import argparse
import json
import os

import jax
import numpy as np

import envs
from envs.env import VecEnv
from rpl_jax.export import config_key, find_policies, load_policy_apply, read_meta
from rpl_jax.plots import plot_tracking_errors
from rpl_jax.rollout import controller_policy, make_episode_fn


def tracking_errors(run, key: jax.Array, params=None) -> tuple[np.ndarray, np.ndarray]:
    """Per-step translation and rotation errors (percent), ``[episodes, T]`` each, from a
    ``make_episode_fn(..., trace=True)`` program (with ``params``: a ``takes_params`` one, a
    single compile for every seed of a run)."""
    metrics = jax.device_get(run(key) if params is None else run(key, params))
    return np.asarray(metrics["translation_error_pct"]).T, np.asarray(metrics["rotation_error_pct"]).T


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="PusherPolicy1")
    p.add_argument("--controller", action="append", help="a controller alone (repeatable; default baseline)")
    p.add_argument("--policy", action="append", default=[], help="a run or policy directory (repeatable)")
    p.add_argument("--angle", type=float, default=25.0, help="final angle in degrees")
    p.add_argument("--episodes", type=int, default=8, help="episodes per controller and per exported seed")
    p.add_argument("--out", default="benchmarks/pusher_tracking")
    args = p.parse_args()
    angle = {"final_angle_range": (args.angle, args.angle)}
    controllers = args.controller or ([] if args.policy else ["baseline"])
    key = jax.random.PRNGKey(0)
    curves: dict = {}
    dt = None
    for name in controllers:
        env, ctrl = envs.make_with_controller(args.env, name, **angle)
        policy, s0 = controller_policy(ctrl)
        curves[f"{name} alone"] = tracking_errors(make_episode_fn(VecEnv(env, args.episodes), policy, s0, trace=True),
                                                  key)
        dt = env.dt
    for run in args.policy:
        parts = []
        compiled: dict = {}  # one program per config, shared by its seeds
        for path in find_policies(run):
            trained_on = read_meta(path)["env"]
            if trained_on != args.env:
                raise SystemExit(f"--policy {path}: trained on {trained_on}, not --env {args.env}")
            env, apply, params, s0 = load_policy_apply(path, **angle)
            ck = config_key(path, params, **angle)
            if ck not in compiled:
                compiled[ck] = make_episode_fn(VecEnv(env, args.episodes), apply, s0, takes_params=True, trace=True)
            parts.append(tracking_errors(compiled[ck], key, params))
            dt = env.dt
        label = f"RPL {os.path.basename(os.path.normpath(run))} ({len(parts)} seed(s))"
        curves[label] = tuple(np.concatenate([part[i] for part in parts]) for i in range(2))
    horizon = next(iter(curves.values()))[0].shape[1]
    t = np.arange(1, horizon + 1) * dt
    paths = plot_tracking_errors(t, curves, args.out, title=f"{args.env}: tracking errors, final angle {args.angle:g} deg")
    print(" ".join(str(p) for p in paths))
    print(json.dumps({label: {"final_translation_error_pct": float(np.median(tr[:, -1])),
                              "final_rotation_error_pct": float(np.median(ro[:, -1])), "episodes": int(tr.shape[0])}
                      for label, (tr, ro) in curves.items()}, indent=1))


if __name__ == "__main__":
    main()
