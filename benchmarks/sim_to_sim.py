"""Sim-to-sim: a controller or an exported policy on our MJX Fetch task and on gymnasium-robotics'.

  python benchmarks/sim_to_sim.py --task FetchPush --controller imperfect --episodes 1000 \\
      --real-episodes 500 --json push_imperfect.json
  python benchmarks/sim_to_sim.py --task FetchPush --policy runs/push_rpl/policy/seed_0
  python benchmarks/sim_to_sim.py --task FetchReach --probe     # the gripper's step response

The real envs (``FetchPush-v4`` etc., C MuJoCo 3.3.7) run in a second Python environment made
by ``benchmarks/sim_to_sim_venv.sh`` (gymnasium-robotics needs mujoco < 3.4, this project
mujoco 4), behind a pipe (``benchmarks/sim_to_sim_server.py``); ``--real-python`` names its
interpreter (default ``.sim2sim/bin/python``, or ``$RPL_JAX_SIM2SIM_PYTHON``). The same policy
function acts on both sides, batched with ``jax.vmap``; every statistic is computed from the
observations alone, by one function, for both:

- ``success``: the final step's ``d < 0.05`` (the Fetch convention), ``final_distance``;
- ``initial_grip``, ``initial_object``: mean reset positions;
- ``final_abs_yaw``: mean ``|c|`` of the object's final Euler angles (``Rx(a) Ry(b) Rz(c)``);
  ``max_tilt``: mean over episodes of the largest angle between the object's z axis and the
  world's, and ``tilted_share``, the share of episodes whose tilt passed 0.2 rad;
- ``grip_step_ratio``: the realised gripper displacement per step projected on the commanded
  one, divided by the commanded ``0.05 |a|``, over steps that command at least 1 cm;
- ``slide_distance`` (Slide): how far the puck's centre moved in xy.

Where our task's object-table friction is one value (FetchPushSlippery's 0.1), the real table
and object get it too. ``--probe`` replaces the episodes with constant actions from the reset (``+y`` at 1 and 0.5,
``-z`` at 1, and zero), and prints the realised share of each step's command over the first
8 steps: the gripper's dynamics, free of contacts. ``--paired`` gives the real envs our
episodes' object positions and goals (meaningful once the resets match).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

import envs  # noqa: E402
from rpl_jax.rollout import controller_policy  # noqa: E402

PROBES = {"+y 1.0": (0.0, 1.0, 0.0, 0.0), "+y 0.5": (0.0, 0.5, 0.0, 0.0), "-z 1.0": (0.0, 0.0, -1.0, 0.0),
          "zero": (0.0, 0.0, 0.0, 0.0)}
PROBE_STEPS = 8


# ---- statistics (one function for both sides) ------------------------------------------------
def episode_stats(obs: np.ndarray, goal: np.ndarray, actions: np.ndarray, has_object: bool, task: str) -> dict:
    """Statistics of ``N`` episodes from observations ``[T+1, N, D]``, goals ``[T+1, N, 3]`` and
    actions ``[T, N, 4]``."""
    grip = obs[:, :, 0:3]
    achieved = obs[:, :, 3:6] if has_object else grip
    d_final = np.linalg.norm(achieved[-1] - goal[-1], axis=-1)
    cmd = 0.05 * actions[:, :, :3]
    moved = np.diff(grip, axis=0)
    norm2 = np.sum(cmd**2, axis=-1)
    big = norm2 > 0.01**2
    ratio = np.sum(moved * cmd, axis=-1)[big] / norm2[big]
    out = {
        "episodes": int(obs.shape[1]),
        "success": float(np.mean(d_final < 0.05)),
        "final_distance": float(np.mean(d_final)),
        "initial_grip": grip[0].mean(axis=0).round(4).tolist(),
        "grip_step_ratio": float(np.mean(ratio)) if ratio.size else None,
        "mean_abs_grip_velp": float(np.mean(np.abs(obs[1:, :, -5:-2]))) if has_object else
        float(np.mean(np.abs(obs[1:, :, 5:8]))),
    }
    if has_object:
        rot = obs[:, :, 11:14]
        tilt = np.arccos(np.clip(np.cos(rot[..., 0]) * np.cos(rot[..., 1]), -1.0, 1.0))
        out.update({
            "initial_object": obs[0, :, 3:6].mean(axis=0).round(4).tolist(),
            "final_abs_yaw": float(np.mean(np.abs(rot[-1, :, 2]))),
            "max_tilt": float(np.mean(tilt.max(axis=0))),
            "tilted_share": float(np.mean(tilt.max(axis=0) > 0.2)),
            "fell_share": float(np.mean(obs[-1, :, 5] < 0.3)),
        })
        if task == "FetchSlide":
            out["slide_distance"] = float(np.mean(np.linalg.norm(obs[-1, :, 3:5] - obs[0, :, 3:5], axis=-1)))
    return out


def probe_stats(obs: np.ndarray, names: list) -> dict:
    """Realised share of each step's command, per probe (rows of ``obs`` [T+1, P, D] in PROBES
    order); for the zero probe, the largest step in metres."""
    grip = obs[:, :, 0:3]
    out = {}
    for i, name in enumerate(names):
        a = np.asarray(PROBES[name][:3])
        moved = np.diff(grip[:, i], axis=0)[:PROBE_STEPS]
        if not a.any():
            out[name] = {"largest_step_m": float(np.abs(moved).max())}
            continue
        cmd = 0.05 * a
        share = moved @ cmd / (cmd @ cmd)
        out[name] = {"share_per_step": np.round(share, 4).tolist(), "mean_share_steps_2_to_8": float(share[1:].mean())}
    return out


# ---- the two sides ---------------------------------------------------------------------------
def make_policy(args):
    if args.policy:
        from rpl_jax.export import load_policy

        env, fn, cstate0 = load_policy(args.policy)
        if type(env).__name__ != args.task:
            raise SystemExit(f"--policy {args.policy} was trained on {type(env).__name__}, not --task {args.task}")
        return env, fn, cstate0
    if args.probe:
        env = envs.make(args.task)
        return env, (lambda obs, s, k: (s, s)), jnp.zeros(4, jnp.float32)  # the action is the state
    env, ctrl = envs.make_with_controller(args.task, args.controller)
    if args.params is not None:
        from rpl_jax.commands.args import params_arg
        from rpl_jax.controller_params import with_params

        ctrl = with_params(ctrl, params_arg(args.params))
    fn, cstate0 = controller_policy(ctrl)
    return env, fn, cstate0


def batched_policy(fn):
    return jax.jit(jax.vmap(fn))


def per_env(cstate0, n: int):
    """A policy's initial state copied to ``n`` envs."""
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), cstate0)


def make_run_ours(env, policy, n: int, steps: int):
    """A jitted ``(key, cstates [n, ...]) -> (obs [T+1, n, ...], actions [T, n, 4])``: ``n``
    episodes of our env in one vmapped scan. Compiled once, run per batch."""
    reset = jax.vmap(env.reset)
    step = jax.vmap(env.step)

    @jax.jit
    def run(key, cstates):
        k0, k1 = jax.random.split(key)
        state = reset(jax.random.split(k0, n))

        def body(carry, k):
            state, cs = carry
            action, cs = jax.vmap(policy)(state.obs, cs, jax.random.split(k, n))
            state = step(state, action)
            return (state, cs), (state.obs, action)

        _, (obs, actions) = jax.lax.scan(body, (state, cstates), jax.random.split(k1, steps))
        obs = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), state.obs, obs)
        return obs, actions

    def numpy_run(seed: int, cstates):
        obs, actions = run(jax.random.key(seed), cstates)
        return {k: np.asarray(v) for k, v in obs.items()}, np.asarray(actions)

    return numpy_run


class RealFetch:
    """The gymnasium-robotics envs in the reference environment, over a pipe."""

    def __init__(self, python: str, task: str, num_envs: int, friction=None):
        if not os.path.exists(python):
            raise SystemExit(f"--real-python {python!r} does not exist: make the reference environment with "
                             "benchmarks/sim_to_sim_venv.sh, or name its interpreter")
        self.proc = subprocess.Popen([python, os.path.join(HERE, "sim_to_sim_server.py")], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, bufsize=1)
        self.call({"cmd": "make", "task": task, "num_envs": num_envs, "friction": friction})

    def call(self, msg: dict) -> dict:
        self.proc.stdin.write(json.dumps(msg) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise SystemExit("the reference environment's server stopped (its error is above)")
        reply = json.loads(line)
        if "error" in reply:
            raise SystemExit(f"reference environment: {reply['error']}")
        return reply

    def close(self):
        self.proc.stdin.write(json.dumps({"cmd": "close"}) + "\n")
        self.proc.stdin.flush()
        self.proc.wait(timeout=30)


def run_real(real: RealFetch, act, cstate0, seeds: list, steps: int, paired=None, cstates=None):
    n = len(seeds)
    msg = {"cmd": "reset", "seeds": seeds}
    if paired is not None:
        msg.update(paired)
    obs = {k: np.asarray(v, np.float32) for k, v in real.call(msg).items()}
    cs = cstates if cstates is not None else per_env(cstate0, n)
    key = jax.random.key(seeds[0])
    trace, actions = [obs], []
    for t in range(steps):
        a, cs = act({k: jnp.asarray(v) for k, v in obs.items()}, cs, jax.random.split(jax.random.fold_in(key, t), n))
        a = np.asarray(a)
        obs = {k: np.asarray(v, np.float32) for k, v in real.call({"cmd": "step", "actions": a.tolist()}).items()}
        trace.append(obs)
        actions.append(a)
    return {k: np.stack([o[k] for o in trace]) for k in trace[0]}, np.stack(actions)


# ---- main ------------------------------------------------------------------------------------
def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--task", required=True, choices=["FetchReach", "FetchPush", "FetchSlide", "FetchPickAndPlace"])
    who = p.add_mutually_exclusive_group()
    who.add_argument("--controller", help="one of the task's controllers (rpl-jax envs)")
    who.add_argument("--policy", help="an exported policy directory (RUN/policy/seed_<s>)")
    who.add_argument("--probe", action="store_true", help="constant actions: the gripper's step response")
    p.add_argument("--params", help="controller parameter overrides, as `rpl-jax rollout --params`: a YAML file "
                                     "or an inline mapping such as '{lateral_tol: 0.05}'")
    p.add_argument("--episodes", type=int, default=1000, help="episodes on our side")
    p.add_argument("--num-envs", type=int, default=250, help="our envs stepped together (one compiled batch)")
    p.add_argument("--real-episodes", type=int, default=500, help="episodes on the real side (0: none)")
    p.add_argument("--real-batch", type=int, default=50, help="real envs stepped together")
    p.add_argument("--real-python", default=os.environ.get("RPL_JAX_SIM2SIM_PYTHON",
                                                           os.path.join(os.path.dirname(HERE), ".sim2sim", "bin", "python")))
    p.add_argument("--paired", action="store_true", help="the real envs get our object positions and goals")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", help="write the result here")
    args = p.parse_args(argv)
    if not (args.controller or args.policy or args.probe):
        p.error("give --controller, --policy or --probe")
    if args.params is not None and not args.controller:
        p.error("--params sets a controller's parameters: give --controller too")
    for name in ("episodes", "num_envs", "real_batch"):
        if getattr(args, name) <= 0:
            p.error(f"--{name.replace('_', '-')} must be positive, got {getattr(args, name)}")
    if args.real_episodes < 0:
        p.error(f"--real-episodes must be >= 0, got {args.real_episodes}")

    env, fn, cstate0 = make_policy(args)
    has_object = getattr(env, "HAS_OBJECT", True)
    # The real table gets our friction where ours is one value (FetchPushSlippery's 0.1).
    fr = getattr(env.cfg, "friction_range", None) if has_object else None
    friction = fr[0] if fr is not None and fr[0] == fr[1] else None
    steps = env.episode_length
    result = {"task": args.task, "controller": args.controller, "params": args.params, "policy": args.policy,
              "probe": args.probe,
              "real_friction": friction,
              "versions": {"python": platform.python_version(), "jax": jax.__version__,
                           "device": jax.devices()[0].device_kind}}
    t0 = time.perf_counter()
    if args.probe:
        names = list(PROBES)
        cs = jnp.asarray([PROBES[k] for k in names], jnp.float32)
        obs, _ = make_run_ours(env, fn, len(names), PROBE_STEPS + 1)(args.seed, cs)
        result["ours"] = probe_stats(obs["observation"], names)
    else:
        b = min(args.num_envs, args.episodes)
        run = make_run_ours(env, fn, b, steps)
        runs = [run(args.seed * 1_000_003 + i, per_env(cstate0, b)) for i in range(-(-args.episodes // b))]
        obs = {k: np.concatenate([r[0][k] for r in runs], axis=1)[:, :args.episodes] for k in runs[0][0]}
        actions = np.concatenate([r[1] for r in runs], axis=1)[:, :args.episodes]
        result["ours"] = episode_stats(obs["observation"], obs["desired_goal"], actions, has_object, args.task)
    result["ours"]["seconds"] = round(time.perf_counter() - t0, 1)

    if args.real_episodes:
        t0 = time.perf_counter()
        act = batched_policy(fn)
        if args.probe:
            names = list(PROBES)
            real = RealFetch(args.real_python, args.task, len(names))
            cs = jnp.asarray([PROBES[k] for k in names], jnp.float32)
            robs, _ = run_real(real, act, None, [args.seed] * len(names), PROBE_STEPS + 1, cstates=cs)
            result["real"] = probe_stats(robs["observation"], names)
        else:
            b = min(args.real_batch, args.real_episodes)
            real = RealFetch(args.real_python, args.task, b, friction)
            traces = []
            for start in range(0, args.real_episodes, b):
                seeds = [args.seed * 1_000_003 + start + i for i in range(b)]
                paired = None
                if args.paired:
                    sl = slice(start % args.episodes, start % args.episodes + b)
                    paired = {"goal": obs["desired_goal"][0, sl].tolist(),
                              "object_xy": obs["observation"][0, sl, 3:5].tolist() if has_object else None}
                traces.append(run_real(real, act, cstate0, seeds, steps, paired))
            robs = np.concatenate([t[0]["observation"] for t in traces], axis=1)[:, :args.real_episodes]
            rgoal = np.concatenate([t[0]["desired_goal"] for t in traces], axis=1)[:, :args.real_episodes]
            ractions = np.concatenate([t[1] for t in traces], axis=1)[:, :args.real_episodes]
            result["real"] = episode_stats(robs, rgoal, ractions, has_object, args.task)
        real.close()
        result["real"]["seconds"] = round(time.perf_counter() - t0, 1)

    text = json.dumps(result, indent=1)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")
    return result


if __name__ == "__main__":
    main()
