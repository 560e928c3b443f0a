"""Batched episode rollouts of a controller (or any per-env policy) and their statistics."""

from __future__ import annotations

import math
import time
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from envs.controller import Controller
from envs.env import VecEnv

# policy(obs_single_env, pstate, key) -> (action, pstate)
PolicyFn = Callable[[Any, Any, jax.Array], tuple]


def controller_policy(ctrl: Controller) -> tuple[PolicyFn, Any]:
    """A controller as a per-env policy plus its initial per-env state."""
    return (lambda obs, s, k: ctrl.step(obs, s, k)), ctrl.init_state()


def progress_printer(label: str, every: float = 10.0, stream: Any = None,
                     compiles: bool = True) -> Callable[[int, int, float], None]:
    """A ``progress`` callback for :func:`evaluate_episodes` that writes to ``stream`` (stderr):
    a line when the first batch (with its compile, unless ``compiles`` is False) starts, then
    at most one every ``every`` seconds with the batches done and the time left."""
    import sys

    out = stream or sys.stderr
    last = [0.0]

    def report(done: int, batches: int, seconds: float) -> None:
        if done == 0:
            what = "compiling the episode program, then " if compiles else ""
            print(f"{label}: {what}{batches} batch(es) of episodes", file=out, flush=True)
        elif done == 1:
            last[0] = seconds
            if batches > 1:
                print(f"{label}: batch 1/{batches} after {seconds:.0f} s (compile included)", file=out, flush=True)
        elif seconds - last[0] >= every or done == batches:
            last[0] = seconds
            left = (seconds / done) * (batches - done)  # a rough share, the first batch's compile included
            print(f"{label}: batch {done}/{batches} after {seconds:.0f} s, about {left:.0f} s left", file=out, flush=True)

    return report


def random_policy(action_size: int) -> tuple[PolicyFn, Any]:
    return (lambda obs, s, k: (jax.random.uniform(k, (action_size,), minval=-1.0, maxval=1.0), s)), ()


def make_episode_fn(venv: VecEnv, policy: Callable, pstate0: Any, *, takes_params: bool = False,
                    trace: bool = False) -> Callable:
    """A jitted ``key -> stats`` running one episode in each of ``venv.num_envs`` envs.

    Stats per env, of its first episode (the steps up to its termination; the rest of the
    ``T`` steps run an auto-reset episode that is not counted): ``success`` (is_success at
    its final step, the Fetch convention; 0 for an episode whose physics diverged),
    ``return`` (sum of its rewards, up to a divergence) and ``final_<m>`` for each of the
    task's metrics ``m`` (e.g. ``final_distance``; at its last finite step), as
    :func:`rpl_jax.evaluate.eval_values` counts them. With ``trace`` the stats are every
    metric at every one of the ``T`` control steps instead, ``{m: [T, num_envs]}``.

    With ``takes_params`` the policy is ``policy(params, obs, pstate, key)`` and the result is
    ``(key, params) -> stats``: one compile serves every ``params`` of the same shapes (e.g.
    the seeds of one run, see :func:`rpl_jax.export.load_policy_apply`).
    """
    n, horizon = venv.num_envs, venv.episode_length
    if takes_params:
        return jax.jit(_episode_runner(venv, policy, pstate0, n, horizon, trace))
    run = _episode_runner(venv, lambda params, obs, s, k: policy(obs, s, k), pstate0, n, horizon, trace)
    return jax.jit(lambda key: run(key, ()))


def _episode_runner(venv: VecEnv, policy: Callable, pstate0: Any, n: int, horizon: int, trace: bool) -> Callable:
    # Each env's stats are those of its first episode, as in rpl_jax.evaluate.rollout: a step
    # counts while no earlier step of the env terminated and none up to it diverged; after
    # that the env runs an auto-reset episode whose rewards and metrics are not added (a
    # diverged step's reward is non-finite). An episode that diverged is a failure.
    def run(key, params):
        k_reset, k_act = jax.random.split(key)
        state = venv.reset(k_reset)
        pstate = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), pstate0)

        def body(carry, k):
            state, pstate, ret, alive, final = carry
            keys = jax.random.split(k, n)
            action, pstate = jax.vmap(policy, in_axes=(None, 0, 0, 0))(params, state.obs, pstate, keys)
            state = venv.step(state, action)
            diverged = state.info["diverged"] > 0
            counts = alive & ~diverged
            ret = ret + jnp.where(counts, state.reward, 0.0)
            final = {m: jnp.where(counts.reshape((n,) + (1,) * (v.ndim - 1)), v, final[m]) for m, v in state.metrics.items()}
            if "is_success" in final:
                final["is_success"] = jnp.where(alive & diverged, jnp.zeros_like(final["is_success"]), final["is_success"])
            alive = counts & ~(state.done > 0)
            return (state, pstate, ret, alive, final), state.metrics

        # The scan carries the state, so a reset's metrics have the structure of a step's.
        final0 = jax.tree_util.tree_map(jnp.zeros_like, state.metrics)
        carry0 = (state, pstate, jnp.zeros((n,), jnp.float32), jnp.ones((n,), bool), final0)
        (_, _, ret, _, final), metrics = jax.lax.scan(body, carry0, jax.random.split(k_act, horizon))
        if trace:
            return metrics
        out = {"return": ret}
        for name, values in final.items():
            out["final_" + name if name != "is_success" else "success"] = values
        return out

    return run


def evaluate_episodes(venv: VecEnv, policy: PolicyFn, pstate0: Any, episodes: int, key: jax.Array, *,
                      episode_fn: Callable | None = None, params: Any = None,
                      progress: Callable[[int, int, float], None] | None = None) -> dict:
    """Runs ``ceil(episodes / num_envs)`` batches and averages the first ``episodes``.

    ``episode_fn``: an already compiled :func:`make_episode_fn` of ``venv`` to reuse (then
    ``policy`` and ``pstate0`` are unused); with ``params`` it is the ``takes_params`` kind and
    runs these parameters. ``progress(done, batches, seconds)`` is called before the first
    batch (``done`` 0) and after each one, ``seconds`` since the start."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes <= 0:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    run = episode_fn or make_episode_fn(venv, policy, pstate0)
    fn = run if params is None else (lambda k: run(k, params))
    batches = math.ceil(episodes / venv.num_envs)
    report = progress or (lambda done, total, seconds: None)
    t0 = time.perf_counter()
    report(0, batches, 0.0)
    first = jax.block_until_ready(fn(jax.random.fold_in(key, 0)))
    compile_and_first = time.perf_counter() - t0
    report(1, batches, compile_and_first)
    results = [first]
    t1 = time.perf_counter()
    for i in range(1, batches):
        results.append(jax.block_until_ready(fn(jax.random.fold_in(key, i))) if progress else fn(jax.random.fold_in(key, i)))
        if progress:
            report(i + 1, batches, time.perf_counter() - t0)
    results = jax.block_until_ready(results)
    steady = time.perf_counter() - t1
    stacked = {k: np.concatenate([np.asarray(r[k]) for r in results])[:episodes] for k in first}
    summary = {k if k != "success" else "success_rate": float(np.mean(v)) for k, v in stacked.items()}
    summary["episodes"] = episodes
    summary["num_envs"] = venv.num_envs
    summary["first_batch_seconds"] = compile_and_first
    if batches > 1:
        summary["env_steps_per_second"] = (batches - 1) * venv.num_envs * venv.episode_length / steady
    return summary
