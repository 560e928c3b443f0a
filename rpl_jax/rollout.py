"""Batched episode rollouts of a controller (or any per-env policy) and their statistics."""

from __future__ import annotations

import math
import time
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from rpl_jax.controller import Controller
from rpl_jax.env import VecEnv

# policy(obs_single_env, pstate, key) -> (action, pstate)
PolicyFn = Callable[[Any, Any, jax.Array], tuple]


def controller_policy(ctrl: Controller) -> tuple[PolicyFn, Any]:
    """A controller as a per-env policy plus its initial per-env state."""
    return (lambda obs, s, k: ctrl.step(obs, s, k)), ctrl.init_state()


def random_policy(action_size: int) -> tuple[PolicyFn, Any]:
    return (lambda obs, s, k: (jax.random.uniform(k, (action_size,), minval=-1.0, maxval=1.0), s)), ()


def make_episode_fn(venv: VecEnv, policy: Callable, pstate0: Any, *, takes_params: bool = False,
                    trace: bool = False) -> Callable:
    """A jitted ``key -> stats`` running one episode in each of ``venv.num_envs`` envs.

    Stats per env: ``success`` (is_success at the final step, the Fetch convention),
    ``return`` (sum of rewards) and ``final_<m>`` for each of the task's metrics ``m``
    (e.g. ``final_distance``). With ``trace`` the stats are every metric at every control
    step instead, ``{m: [T, num_envs]}``.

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
    def run(key, params):
        k_reset, k_act = jax.random.split(key)
        state = venv.reset(k_reset)
        pstate = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), pstate0)

        def body(carry, k):
            state, pstate, ret = carry
            keys = jax.random.split(k, n)
            action, pstate = jax.vmap(policy, in_axes=(None, 0, 0, 0))(params, state.obs, pstate, keys)
            state = venv.step(state, action)
            return (state, pstate, ret + state.reward), state.metrics

        (state, _, ret), metrics = jax.lax.scan(
            body, (state, pstate, jnp.zeros((n,), jnp.float32)), jax.random.split(k_act, horizon)
        )
        if trace:
            return metrics
        out = {"return": ret}
        for name, values in metrics.items():
            out["final_" + name if name != "is_success" else "success"] = values[-1]
        return out

    return run


def evaluate_episodes(venv: VecEnv, policy: PolicyFn, pstate0: Any, episodes: int, key: jax.Array, *,
                      episode_fn: Callable | None = None, params: Any = None) -> dict:
    """Runs ``ceil(episodes / num_envs)`` batches and averages the first ``episodes``.

    ``episode_fn``: an already compiled :func:`make_episode_fn` of ``venv`` to reuse (then
    ``policy`` and ``pstate0`` are unused); with ``params`` it is the ``takes_params`` kind and
    runs these parameters."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes <= 0:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    run = episode_fn or make_episode_fn(venv, policy, pstate0)
    fn = run if params is None else (lambda k: run(k, params))
    batches = math.ceil(episodes / venv.num_envs)
    t0 = time.perf_counter()
    first = jax.block_until_ready(fn(jax.random.fold_in(key, 0)))
    compile_and_first = time.perf_counter() - t0
    results = [first]
    t1 = time.perf_counter()
    for i in range(1, batches):
        results.append(fn(jax.random.fold_in(key, i)))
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
