"""MJX analytic gradient of a controller's task loss vs central finite differences, as JSON.

    JAX_PLATFORMS=cpu PYTHONPATH=. python benchmarks/gradient_check.py \\
        --case reach --episodes 4 --steps 6 --batches 2

Cases: ``reach`` (FetchReach p-controller ``gain`` from 0.3: smooth, no contact) and
``push`` (FetchPush imperfect ``push_gain``, ``standoff`` at their defaults: through contact).
For each of ``--batches`` independent episode batches (same keys for both estimates) it
reports, per finite-difference step (a share of the parameter's range), the cosine
similarity and each parameter's relative error (see ``rpl_jax.controller_tuning``), and the
zeroth-order estimate of the Gaussian-smoothed loss's gradient (``--sigma``, ``--pairs``)
against the finite differences of the loss it smooths: the deployed controller's (hard
gates), on the same episodes.
"""

from __future__ import annotations

import argparse
import json
import time

import jax

import envs
from rpl_jax.controller_params import initial_phi, with_params
from rpl_jax.controller_tuning import (batch_loss_fn, compare, finite_difference, smoothed_value_and_grad_fn,
                                      value_and_grad_fn)

CASES = {
    "reach": ("FetchReach", "p", {"gain": 0.3}, ["gain"]),
    "push": ("FetchPush", "imperfect", {}, ["push_gain", "standoff"]),
}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--case", choices=sorted(CASES), required=True)
    p.add_argument("--episodes", type=int, default=4)
    p.add_argument("--steps", type=int, default=6)
    p.add_argument("--batches", type=int, default=2, help="independent episode batches")
    p.add_argument("--rel-steps", default="0.001,0.01,0.05", help="finite-difference steps (share of range)")
    p.add_argument("--sigma", type=float, default=0.05, help="smoothed estimate: share of each range")
    p.add_argument("--pairs", type=int, default=16, help="smoothed estimate: antithetic pairs")
    args = p.parse_args()

    env_name, ctrl_name, start, names = CASES[args.case]
    env, ctrl = envs.make_with_controller(env_name, ctrl_name)
    ctrl = with_params(ctrl, start)
    phi = initial_phi(ctrl)
    grad_fn = value_and_grad_fn(env, ctrl, args.steps, names)
    smoothed_fn = smoothed_value_and_grad_fn(env, ctrl, args.steps, names, sigma=args.sigma, pairs=args.pairs)
    loss = lambda ph, k: grad_fn(ph, k)[0]  # noqa: E731  (the same compiled rollout)
    hard_loss = jax.jit(batch_loss_fn(env, ctrl, args.steps, differentiable=False))
    t0 = time.perf_counter()
    jax.block_until_ready(grad_fn(phi, jax.random.split(jax.random.key(0), args.episodes)))
    compile_s = time.perf_counter() - t0
    batches = []
    for b in range(args.batches):
        keys = jax.random.split(jax.random.key(b), args.episodes)
        value, grads = grad_fn(phi, keys)
        per_step = {}
        for rel in (float(r) for r in args.rel_steps.split(",")):
            per_step[str(rel)] = compare({k: grads[k] for k in names},
                                         finite_difference(loss, phi, keys, rel, ctrl.ranges, names))
        s_value, s_grads = smoothed_fn(phi, keys)
        smoothed = {k: float(s_grads[k]) for k in names}
        vs_fd = {}
        for rel in args.rel_steps.split(","):
            c = compare(smoothed, finite_difference(hard_loss, phi, keys, float(rel), ctrl.ranges, names))
            for v in c["per_parameter"].values():
                v["smoothed"] = v.pop("analytic")  # compare() names its first argument "analytic"
            vs_fd[rel] = c
        batches.append({"batch": b, "loss": float(value), "by_fd_step": per_step,
                        "smoothed": {"loss_hard_gates": float(s_value), "grad": smoothed, "vs_fd": vs_fd}})
    print(json.dumps({
        "case": args.case, "env": env_name, "controller": ctrl_name, "at": {k: float(phi[k]) for k in names},
        "episodes": args.episodes, "steps": args.steps, "batches": batches,
        "sigma": args.sigma, "pairs": args.pairs, "compile_and_first_s": compile_s, "jax": jax.__version__,
        "device": str(jax.devices()[0]),
    }, indent=1))


if __name__ == "__main__":
    main()
