"""Seed 000 figure 2b/2c for our pusher: translation and rotation error over time.

  python benchmarks/plot_pusher_tracking.py --env PusherPolicy1 --angle 25 --episodes 8 --out benchmarks/pusher_tracking

Runs the baseline controller (no residual) for one final angle and plots the per-step
relative errors (median and standard error over episodes; episodes differ only in the
reset key, the final angle is fixed).
"""

from __future__ import annotations

import argparse

import jax
import numpy as np

import envs
from rpl_jax.env import VecEnv
from rpl_jax.plots import plot_tracking_errors
from rpl_jax.rollout import controller_policy


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="PusherPolicy1")
    p.add_argument("--controller", default="baseline")
    p.add_argument("--angle", type=float, default=25.0, help="final angle in degrees")
    p.add_argument("--episodes", type=int, default=8)
    p.add_argument("--out", default="benchmarks/pusher_tracking")
    args = p.parse_args()
    env, ctrl = envs.make_with_controller(args.env, args.controller, final_angle_range=(args.angle, args.angle))
    venv = VecEnv(env, args.episodes)
    policy, s0 = controller_policy(ctrl)
    horizon = venv.episode_length

    @jax.jit
    def run(key):
        k0, k1 = jax.random.split(key)
        state = venv.reset(k0)
        pstate = jax.tree_util.tree_map(lambda x: np.broadcast_to(x, (args.episodes,) + np.shape(x)), s0)

        def body(carry, k):
            state, ps = carry
            a, ps = jax.vmap(policy)(state.obs, ps, jax.random.split(k, args.episodes))
            state = venv.step(state, a)
            return (state, ps), (state.metrics["translation_error_pct"], state.metrics["rotation_error_pct"])

        return jax.lax.scan(body, (state, pstate), jax.random.split(k1, horizon))[1]

    trans, rot = jax.device_get(run(jax.random.PRNGKey(0)))  # [T, E] each
    t = np.arange(1, horizon + 1) * env.dt
    paths = plot_tracking_errors(t, {f"{args.controller} (final angle {args.angle:g} deg)": (trans.T, rot.T)},
                                 args.out, title=f"{args.env}: baseline tracking errors")
    print(" ".join(str(p) for p in paths))
    print(f"final translation error {np.median(trans[-1]):.1f} %, final rotation error {np.median(rot[-1]):.1f} % (median)")


if __name__ == "__main__":
    main()
