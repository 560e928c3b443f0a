"""Peer baseline: brax's own SAC or PPO (brax.training.agents) training OUR FetchPush.

  python benchmarks/peer_brax.py --algo sac --num-envs 2048 --env-steps 20000000 \
      --wall-cap 480 --out peer_sac.json

The task is ``envs.make(--env)`` (``--set`` overrides it, e.g. ``reward_type=dense``), seen
through ``rpl_jax.interop.brax.BraxEnv`` (the library's ``brax.envs.Env`` adapter, docs/interop.md)
under a small wrapper, :class:`PeerTask`: the observation is ``[observation, desired_goal]``
flattened into one vector (what our learners see, before normalisation), the reward is ours
(``compute_reward``: sparse -1/0 by default), episodes are truncated at the task's horizon by
brax's ``EpisodeWrapper``. There is no HER: brax has none.

Reported: brax's deterministic evaluation every ``--env-steps / --num-evals`` env steps,
with ``eval_success`` = our ``is_success`` at the episode's last step (the Fetch convention
our ``eval_success`` uses), against env steps and wall-clock seconds since ``train()`` was
called (compiles included), plus brax's own ``training/sps``. One JSON document (``--out``,
rewritten after every evaluation so a killed run keeps its curve; a summary is the last line
of stdout).

Resets: brax's stock ``AutoResetWrapper`` returns every env to ITS FIRST reset state, so a
run would see only ``num_envs`` fixed (object, goal) layouts. ``--reset fresh`` (default)
wraps with ``rpl_jax.interop.brax.wrap``, whose auto-reset draws a fresh episode (new object,
goal and randomised parameters) from a per-env key stream, as our ``VecEnv`` does;
``--reset brax`` keeps brax's.

Compatibility: brax 0.14.2 calls ``jax.device_put_replicated``, which current JAX removed.
This script (only this script) puts back a stand-in that stacks the tree along a new leading
axis, one slice per device (placed on the one device, or sharded over several).

Divergence: a step whose physics, observation or reward is not finite ends its episode
(done = 1, values zeroed), counted in the ``diverged`` metric, so brax resets that env (the
adapter's ``end_on_divergence``).

Wall-clock cap: brax's ``train()`` cannot be stopped between its evaluations, so the cap is
checked at each evaluation (``progress_fn``): the run stops at the first evaluation past
``--wall-cap`` seconds. Keep ``--env-steps / --num-evals`` small enough for that granularity.

Exit status: 0 on a finished (or capped) run, 1 when brax raised (the JSON then holds the
traceback under ``error``), 2 when brax cannot be imported or an argument is invalid.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import platform
import sys
import time
import traceback

import jax
import jax.numpy as jnp
import numpy as np

import envs
from envs.env import flatten_obs
from rpl_jax.commands.args import positive_float_arg, positive_int_arg


class WallCapReached(Exception):
    """Raised from brax's progress_fn to stop ``train()`` at the wall-clock cap."""


def install_device_put_replicated_shim() -> bool:
    """Adds ``jax.device_put_replicated`` where JAX lacks it (brax 0.14.2 calls it).

    The stand-in stacks every leaf along a new leading axis, one slice per device, and
    shards that axis over the devices (what pmap'ed code expects). Returns whether it was
    installed."""
    if hasattr(jax, "device_put_replicated"):
        return False

    def device_put_replicated(x, devices):
        devices = list(devices)
        stacked = jax.tree_util.tree_map(lambda a: jnp.stack([jnp.asarray(a)] * len(devices)), x)
        if len(devices) == 1:
            return jax.device_put(stacked, devices[0])
        mesh = jax.sharding.Mesh(np.array(devices), ("replica",))
        return jax.device_put(stacked, jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("replica")))

    jax.device_put_replicated = device_put_replicated
    return True


def import_brax():
    """brax's modules used here, or SystemExit(2) with what to do."""
    try:
        from rpl_jax.interop import brax as rpl_brax  # first: it imports MJX without its Warp probe's lines

        import brax
        from brax.envs import base as brax_base
        from brax.training.agents.ppo import networks as ppo_networks
        from brax.training.agents.ppo import train as ppo
        from brax.training.agents.sac import networks as sac_networks
        from brax.training.agents.sac import train as sac
    except ImportError as e:
        print(
            f"peer_brax: cannot import brax ({e}). Install brax 0.14.2 (it pulls jaxopt and "
            "ml-collections, which its training code imports): `pip install '.[brax]'`, or, offline, "
            "wheels carried in .whl/ (`. benchmarks/device_setup.sh` installs them).",
            file=sys.stderr,
        )
        raise SystemExit(2) from None
    return {
        "brax": brax, "base": brax_base, "rpl_brax": rpl_brax, "sac": sac, "ppo": ppo,
        "sac_networks": sac_networks, "ppo_networks": ppo_networks,
    }


def make_adapter(b, env):
    """Our single-instance goal task as a ``brax.envs.base.Env``: the library's
    ``rpl_jax.interop.brax.BraxEnv`` (physics, goal and per-episode parameters in
    ``pipeline_state``, so brax's resets replace the episode whole; a non-finite step ends its
    episode with values zeroed and ``diverged`` = 1) under :class:`PeerTask`, which gives the
    policy ``[observation, desired_goal]`` and the metrics of the evaluation (summed over an
    episode by brax's wrappers): ``success`` = is_success at the last step, ``is_success`` =
    successful steps, ``final_distance`` = object-goal distance at the last step, ``diverged``."""
    if not env.goal_conditioned:
        raise ValueError(f"{type(env).__name__} is not goal-conditioned; the adapter expects goal observations")
    base_env = b["rpl_brax"].BraxEnv(env)
    horizon = int(env.episode_length)
    obs_size = int(sum(env.observation_spec()[k][0] for k in ("observation", "desired_goal")))

    class PeerTask(b["base"].Wrapper):
        def _peer(self, state, last):
            obs = flatten_obs(base_env.unflatten_obs(state.obs))  # zeros where the step diverged
            metrics = dict(state.metrics)
            distance = metrics.pop("distance")
            metrics.update(success=metrics["is_success"] * last, final_distance=distance * last)
            return state.replace(obs=obs, metrics=metrics)

        def reset(self, rng):
            return self._peer(self.env.reset(rng), jnp.zeros((), jnp.float32))

        def step(self, state, action):
            state = self.env.step(state, action)
            return self._peer(state, (state.pipeline_state.t >= horizon).astype(jnp.float32))

        @property
        def observation_size(self):
            return obs_size

    return PeerTask(base_env)


def make_fresh_wrap(b):
    """``wrap_env_fn`` for brax's trainers: vmap, episode horizon, and an auto-reset that
    draws a NEW episode from a per-env key stream (``rpl_jax.interop.brax.wrap``; brax's own
    returns to the first state)."""
    return b["rpl_brax"].wrap


def _scalar(v):
    try:
        f = float(np.asarray(v))
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def time_to(evals: list[dict], thresholds=(0.9, 0.95)) -> dict:
    out = {}
    for thr in thresholds:
        hit = next((e for e in evals if e.get("eval_success") is not None and e["eval_success"] >= thr), None)
        out[str(thr)] = None if hit is None else {"env_steps": hit["env_steps"], "wall_s": hit["wall_s"]}
    return out


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algo", choices=("sac", "ppo"), default="sac")
    p.add_argument("--env", default="FetchPush")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="task overrides (YAML values)")
    p.add_argument("--num-envs", type=positive_int_arg, default=2048)
    p.add_argument("--env-steps", type=positive_int_arg, default=20_000_000, help="env-step budget (num_timesteps)")
    p.add_argument("--wall-cap", type=positive_float_arg, default=480.0,
                   help="seconds; checked at each evaluation (see the module docstring)")
    p.add_argument("--num-evals", type=positive_int_arg, default=40)
    p.add_argument("--num-eval-envs", type=positive_int_arg, default=256)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--reset", choices=("fresh", "brax"), default="fresh")
    p.add_argument("--discount", type=float, default=0.98)
    p.add_argument("--lr", type=positive_float_arg, default=None, help="default: SAC 1e-3, PPO 1e-3")
    p.add_argument("--hidden", type=positive_int_arg, nargs="+", default=[256, 256, 256])
    p.add_argument("--batch-size", type=positive_int_arg, default=None, help="default: SAC 1024, PPO 512")
    p.add_argument("--reward-scaling", type=positive_float_arg, default=1.0)
    # SAC
    p.add_argument("--grad-updates-per-step", type=positive_int_arg, default=40,
                   help="SAC: updates per actor step of num_envs env steps (40 x 1024 / 2048 = 20 replays, "
                        "the update-to-data ratio of configs/fetch_push/rpl_ddpg_her.yaml on a GPU)")
    p.add_argument("--min-replay", type=int, default=32768, help="SAC: transitions collected before updates")
    p.add_argument("--max-replay", type=positive_int_arg, default=2_600_000, help="SAC: replay capacity (transitions)")
    p.add_argument("--tau", type=positive_float_arg, default=0.005, help="SAC target averaging (1 - polyak)")
    # PPO
    p.add_argument("--unroll-length", type=positive_int_arg, default=10)
    p.add_argument("--num-minibatches", type=positive_int_arg, default=32)
    p.add_argument("--updates-per-batch", type=positive_int_arg, default=8)
    p.add_argument("--entropy-cost", type=float, default=1e-2)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    if args.batch_size is None:
        args.batch_size = 1024 if args.algo == "sac" else 512
    if args.lr is None:
        args.lr = 1e-3
    if not 0.0 < args.discount <= 1.0:
        p.error(f"--discount must be in (0, 1], got {args.discount}")
    if args.algo == "ppo" and (args.batch_size * args.num_minibatches) % args.num_envs:
        p.error(f"PPO needs batch_size x num_minibatches ({args.batch_size} x {args.num_minibatches}) "
                f"divisible by num_envs ({args.num_envs})")
    if args.algo == "sac" and args.min_replay >= args.env_steps:
        p.error(f"--min-replay ({args.min_replay}) must be below --env-steps ({args.env_steps})")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    import yaml

    overrides = {k: yaml.safe_load(v) for k, v in (s.split("=", 1) for s in args.set)}
    b = import_brax()
    shim = install_device_put_replicated_shim()
    env = envs.make(args.env, **overrides)
    task = make_adapter(b, env)
    horizon = int(env.episode_length)
    wrap_fn = make_fresh_wrap(b) if args.reset == "fresh" else None

    evals: list[dict] = []
    t_start = time.perf_counter()
    import mujoco

    meta = {
        "device": str(jax.devices()[0].device_kind), "platform": jax.devices()[0].platform,
        "jax": jax.__version__, "brax": b["brax"].__version__, "mujoco": mujoco.__version__,
        "python": platform.python_version(), "device_put_replicated_shim": shim,
        "argv": sys.argv[1:], "args": vars(args), "env_overrides": overrides,
        "reward_type": getattr(getattr(env, "cfg", None), "reward_type", None), "episode_length": horizon,
        "observation_size": task.observation_size,
    }
    utd = args.grad_updates_per_step * args.batch_size / args.num_envs if args.algo == "sac" else None

    def build_doc(stopped: str, error: str | None) -> dict:
        # Steady-state env steps/s between the first and the last evaluation after step 0
        # (the first one closes the compiling epoch; evaluations stay in, as in our epochs).
        timed = [e for e in evals if e["env_steps"] > 0]
        steady = None
        if len(timed) >= 2 and timed[-1]["wall_s"] > timed[0]["wall_s"]:
            steady = (timed[-1]["env_steps"] - timed[0]["env_steps"]) / (timed[-1]["wall_s"] - timed[0]["wall_s"])
        sps = [e["training_sps"] for e in timed if e["training_sps"]]
        summary = {
            "algo": f"brax_{args.algo}", "env": args.env, "num_envs": args.num_envs, "stopped": stopped,
            "env_steps": evals[-1]["env_steps"] if evals else 0, "total_wall_s": time.perf_counter() - t_start,
            "final_eval_success": evals[-1]["eval_success"] if evals else None,
            "best_eval_success": max((e["eval_success"] for e in evals if e["eval_success"] is not None), default=None),
            "env_steps_per_second": steady,
            "brax_training_sps_median": float(np.median(sps)) if sps else None,
            "utd": utd, "time_to": time_to(evals),
        }
        # ``rows``: the report generator's throughput table (benchmarks/report.py).
        rows = [{"kind": "peer", "algo": summary["algo"], "env": args.env, "num_envs": args.num_envs,
                 "env_steps_per_second": steady, "utd": utd}] if steady else []
        return {"meta": meta, "summary": summary, "evals": evals, "rows": rows, "error": error}

    def write(doc: dict) -> None:
        if args.out:
            os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
            tmp = args.out + ".tmp"
            with open(tmp, "w") as f:
                json.dump(doc, f, indent=1)
            os.replace(tmp, args.out)

    def progress(step, metrics):
        wall = time.perf_counter() - t_start
        row = {"env_steps": int(step), "wall_s": wall,
               "eval_success": _scalar(metrics.get("eval/episode_success")),
               "eval_return": _scalar(metrics.get("eval/episode_reward")),
               "eval_final_distance": _scalar(metrics.get("eval/episode_final_distance")),
               "training_sps": _scalar(metrics.get("training/sps")),
               "eval_seconds": _scalar(metrics.get("eval/epoch_eval_time")),
               "metrics": {k: _scalar(v) for k, v in metrics.items()}}
        evals.append(row)
        print(json.dumps({k: v for k, v in row.items() if k != "metrics"}), flush=True)
        write(build_doc("running", None))  # a run killed from outside still leaves its curve
        if wall > args.wall_cap:
            raise WallCapReached(f"wall-clock cap {args.wall_cap:.0f}s passed at {wall:.0f}s ({step} env steps)")

    common = dict(
        environment=task, num_timesteps=args.env_steps, episode_length=horizon, num_envs=args.num_envs,
        num_eval_envs=args.num_eval_envs, learning_rate=args.lr, discounting=args.discount, seed=args.seed,
        batch_size=args.batch_size, num_evals=args.num_evals, normalize_observations=True,
        reward_scaling=args.reward_scaling, deterministic_eval=True, progress_fn=progress,
    )
    if wrap_fn is not None:
        common["wrap_env_fn"] = wrap_fn
    hidden = tuple(args.hidden)
    if args.algo == "sac":
        train_fn = b["sac"].train
        kwargs = dict(common, tau=args.tau, min_replay_size=args.min_replay, max_replay_size=args.max_replay,
                      grad_updates_per_step=args.grad_updates_per_step,
                      network_factory=functools.partial(b["sac_networks"].make_sac_networks, hidden_layer_sizes=hidden))
    else:
        train_fn = b["ppo"].train
        kwargs = dict(common, unroll_length=args.unroll_length, num_minibatches=args.num_minibatches,
                      num_updates_per_batch=args.updates_per_batch, entropy_cost=args.entropy_cost,
                      network_factory=functools.partial(b["ppo_networks"].make_ppo_networks,
                                                        policy_hidden_layer_sizes=hidden,
                                                        value_hidden_layer_sizes=hidden))

    stopped, error = "budget", None
    try:
        train_fn(**kwargs)
    except WallCapReached as e:
        stopped = "wall_cap"
        print(f"peer_brax: {e}", file=sys.stderr)
    except Exception:  # recorded whole in the JSON: the point of the peer run is to know what failed
        stopped, error = "error", traceback.format_exc()
        print(error, file=sys.stderr)
    doc = build_doc(stopped, error)
    write(doc)
    print(json.dumps({"meta": meta, "summary": doc["summary"], "error": error}))
    return 1 if error else 0


if __name__ == "__main__":
    sys.exit(main())
