"""Gymnasium vector env throughput against the native jitted batch, at the same num_envs.

  JAX_PLATFORMS=cpu python benchmarks/gym_throughput.py --env FetchReach --num-envs 16 256 --out gym.json

What the host round trip costs (docs/interop.md, "Throughput"). Three ways to run the same
``VecEnv`` batch for ``--steps`` control steps of seeded random actions (auto-resets included):

- ``native_scan``: ``--steps`` steps in one jitted ``lax.scan`` (how rpl_jax's trainers roll
  out: the actions are made on the device, nothing comes back to Python between steps);
- ``native_loop``: the jitted ``VecEnv.step`` called once a step from Python on device arrays
  (dispatch per step, no host transfer);
- ``gymnasium``: ``rpl_jax.interop.gymnasium.GymVectorEnv.step`` with NumPy actions (what a
  Gymnasium learner does): a host-to-device copy of the actions, the jitted step, one
  device-to-host copy of observation, reward, flags, metrics and the final observation, and
  the info dict built in Python.

Figures are env steps per second (num_envs x control steps / wall seconds), the best of
``--repeats`` timed passes after a compiling one, taken in rounds (each way once a round, so a
busy spell of a shared machine hits all three); ``gym_over_native_loop`` is the Gymnasium
figure as a fraction of ``native_loop``'s and ``host_ms_per_step`` the extra wall time a step
takes through Gymnasium. One JSON document (``--out``) and one line per row on stdout.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

import envs
from envs.env import VecEnv
from rpl_jax.commands.args import positive_int_arg


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def measure(name: str, num_envs: int, steps: int, repeats: int, seed: int = 0) -> dict:
    from rpl_jax.interop.gymnasium import GymVectorEnv

    task = envs.make(name)
    vec = VecEnv(task, num_envs)
    a_size = vec.action_size
    key = jax.random.PRNGKey(seed)
    dev_actions = jax.random.uniform(jax.random.PRNGKey(seed + 1), (steps, num_envs, a_size), jnp.float32, -1.0, 1.0)
    np_actions = np.asarray(dev_actions)

    reset = jax.jit(vec.reset)
    step = jax.jit(vec.step)

    @jax.jit
    def scan(state, actions):
        return jax.lax.scan(lambda s, a: (vec.step(s, a), s.reward), state, actions)

    def native_scan():
        jax.block_until_ready(scan(reset(key), dev_actions))

    def native_loop():
        s = reset(key)
        for a in dev_actions:
            s = step(s, a)
        jax.block_until_ready(s)

    gym = GymVectorEnv(task, num_envs=num_envs)

    def gymnasium_steps():
        gym.reset(seed=seed)
        for a in np_actions:
            gym.step(a)

    row = {"env": name, "num_envs": num_envs, "steps": steps}
    ways = {"native_scan": native_scan, "native_loop": native_loop, "gymnasium": gymnasium_steps}
    for label, fn in ways.items():
        row[f"{label}_first_pass_s"] = _timed(fn)  # compiles
    # Timed passes in rounds (each way once a round), so a busy spell of the machine hits all three.
    best = dict.fromkeys(ways, float("inf"))
    for _ in range(repeats):
        for label, fn in ways.items():
            best[label] = min(best[label], _timed(fn))
    for label in ways:
        row[f"{label}_sps"] = num_envs * steps / best[label]
    row["gym_over_native_loop"] = row["gymnasium_sps"] / row["native_loop_sps"]
    row["gym_over_native_scan"] = row["gymnasium_sps"] / row["native_scan_sps"]
    row["host_ms_per_step"] = 1e3 * num_envs * (1.0 / row["gymnasium_sps"] - 1.0 / row["native_loop_sps"])
    return row


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="FetchReach")
    p.add_argument("--num-envs", type=positive_int_arg, nargs="+", default=[16, 256])
    p.add_argument("--steps", type=positive_int_arg, default=200, help="control steps per timed pass")
    p.add_argument("--repeats", type=positive_int_arg, default=5, help="timed passes (the best is reported)")
    p.add_argument("--out", default=None)
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    import gymnasium
    import mujoco

    dev = jax.devices()[0]
    meta = {
        "device": str(dev.device_kind), "platform": dev.platform, "cpu_count": os.cpu_count(),
        "jax": jax.__version__, "mujoco": mujoco.__version__, "gymnasium": gymnasium.__version__,
        "numpy": np.__version__, "python": platform.python_version(), "args": vars(args),
    }
    rows = []
    for n in args.num_envs:
        row = measure(args.env, n, args.steps, args.repeats)
        rows.append(row)
        print(json.dumps(row), flush=True)
    doc = {"meta": meta, "rows": rows}
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as f:
            json.dump(doc, f, indent=1)
    print(json.dumps({"meta": meta}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
