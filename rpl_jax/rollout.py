"""The rollout engine: episodes of a batched env (:class:`envs.env.VecEnv`) and their statistics.

:func:`run_steps` resets every env and scans its ``T`` steps with a policy, keeping per step
what the caller records: the training collection's transitions (:func:`rollout`) or the env's
rewards and metrics (:func:`make_episode_fn`, behind ``rpl-jax rollout``, ``eval`` and
``tune``). Both count each env's first episode the same way (:func:`first_episode`,
:func:`first_episode_values`): steps after its termination belong to an auto-reset episode,
and a step whose physics diverged (``info["diverged"]``, :mod:`envs.env`) and every later step
of its row are dropped; an episode a divergence cut short is a failure.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from envs.controller import Controller
from envs.env import VecEnv
from rpl_jax.residual import init_cstate, reset_cstate
from rpl_jax.tracing import batched_like

# policy(obs_single_env, pstate, key) -> (action, pstate): one env (e.g. ResidualPolicy.act)
PolicyFn = Callable[[Any, Any, jax.Array], tuple]


def controller_policy(ctrl: Controller) -> tuple[PolicyFn, Any]:
    """A controller as a per-env policy plus its initial per-env state."""
    return (lambda obs, s, k: ctrl.step(obs, s, k)), ctrl.init_state()


def random_policy(action_size: int) -> tuple[PolicyFn, Any]:
    """Uniform random actions in [-1, 1] as a per-env policy (no state)."""
    return (lambda obs, s, k: (jax.random.uniform(k, (action_size,), minval=-1.0, maxval=1.0), s)), ()


def run_steps(venv: VecEnv, policy: Callable, pstate: Any, key: jax.Array, record: Callable,
              reset_pstate: Callable | None = None) -> Any:
    """Resets ``venv`` and runs its ``T`` steps; returns ``record``'s outputs, leaves ``[T, N, ...]``.

    Args:
      policy: ``(obs [N, ...], pstate, key) -> (action [N, A], extra, pstate)`` on the batch.
      pstate: the policy's state, leaves ``[N, ...]``.
      record: ``(state, extra, next_state) -> pytree``: what one step keeps.
      reset_pstate: ``(pstate, episode_end [N]) -> pstate`` after each step, or None (kept).
    """
    k_reset, k_steps = jax.random.split(key)
    # Batched from the start under a vmap over runs, so the scan batches its body once.
    state, pstate = batched_like((venv.reset(k_reset), pstate), key)

    def step(carry, k):
        state, pstate = carry
        action, extra, pstate = policy(state.obs, pstate, k)
        nxt = venv.step(state, action)
        out = record(state, extra, nxt)
        if reset_pstate is not None:
            pstate = reset_pstate(pstate, nxt.info["episode_end"])
        return (nxt, pstate), out

    return jax.lax.scan(step, (state, pstate), jax.random.split(k_steps, venv.episode_length))[1]


def first_episode(terminated: jax.Array, diverged: jax.Array) -> jax.Array:
    """Which steps ``[N, T]`` (bool) belong to each env's first episode: no earlier step of the
    row terminated and none up to this one diverged."""
    done_before = jnp.cumsum(terminated, axis=1) - terminated
    return (done_before == 0) & (jnp.cumsum(diverged, axis=1) == 0)


def last_valid(x: jax.Array, length: jax.Array) -> jax.Array:
    """``x`` ``[N, T, ...]`` at each row's last valid step (``length`` ``[N]`` valid steps
    from the start), 0 where a row has none."""
    index = jnp.reshape(jnp.maximum(length - 1, 0), (-1, 1) + (1,) * (x.ndim - 2))
    some = jnp.reshape(length > 0, (-1,) + (1,) * (x.ndim - 2))
    return jnp.where(some, jnp.take_along_axis(x, index, axis=1)[:, 0], jnp.zeros((), x.dtype))


def sum_in_step_order(x: jax.Array) -> jax.Array:
    """``x`` ``[N, T]`` summed over steps one after another from 0 (an accumulating scan's bits)."""
    return jax.lax.scan(lambda acc, xt: (acc + xt, None), jnp.zeros(x.shape[:1], x.dtype), jnp.swapaxes(x, 0, 1))[0]


def first_episode_values(valid: jax.Array, terminated: jax.Array, reward: jax.Array, metrics: dict,
                         step_order: bool = False) -> tuple[jax.Array, jax.Array, dict]:
    """``(length, return, finals)`` per env ``[N]`` of its first episode: its valid steps, the
    sum of its rewards and, for each metric ``m`` (leaves ``[N, T, ...]``), its value at the
    last valid step, where ``is_success`` is 0 for an episode cut short by a divergence
    (shorter than ``T`` and not terminated). ``valid``: :func:`first_episode`'s mask (bool or
    0/1 floats). ``step_order``: the return summed step by step (:func:`sum_in_step_order`),
    else as XLA's reduction sums it (the two can differ in the last bits)."""
    weights = valid.astype(reward.dtype)
    length = jnp.sum(valid, axis=1).astype(jnp.int32)
    cut = (length < valid.shape[1]) & ~(jnp.sum(terminated * weights, axis=1) > 0)
    ret = sum_in_step_order(jnp.where(weights > 0, reward, 0.0)) if step_order else jnp.sum(reward * weights, axis=1)
    finals = {k: last_valid(v, length) for k, v in metrics.items()}
    if "is_success" in finals:
        finals["is_success"] = jnp.where(cut, jnp.zeros_like(finals["is_success"]), finals["is_success"])
    return length, ret, finals


def rollout(venv: VecEnv, policy: Callable, controller: Controller | None, key: jax.Array, goal: bool) -> dict:
    """The training collection: one episode per env with the batched residual policy
    ``policy(obs, cstate, key) -> (action, residual, cstate)`` (:meth:`rpl_jax.policy.ResidualPolicy.act_envs`),
    the controller's state restored at every episode end.

    Returns ``{"step": transitions, "valid", "is_success", "metrics", "diverged"}``, leaves
    ``[N, T, ...]`` where ``step`` holds ``obs``, ``action`` (the residual), ``reward``,
    ``terminated``, ``next_obs`` (for goal tasks only ``observation`` and ``achieved_goal``: the
    goal is per episode); ``metrics`` holds the env's other per-env scalar metrics (e.g. the
    screw cap's ``mean_abs_torque``); ``step``, ``is_success`` and ``metrics`` are zero where not ``valid``
    (:func:`first_episode`), so no non-finite value reaches the buffer or the normaliser;
    ``diverged`` flags every divergence reset (also in auto-reset tails).
    """
    scanned = run_steps(venv, policy, init_cstate(controller, venv.num_envs), key, _transition(goal),
                        lambda cstate, end: reset_cstate(controller, cstate, end))
    steps, success, metrics, diverged = jax.tree_util.tree_map(lambda x: jnp.swapaxes(x, 0, 1), scanned)
    valid = first_episode(steps["terminated"], diverged)

    def masked(x):
        return jnp.where(jnp.reshape(valid, valid.shape + (1,) * (x.ndim - 2)), x, jnp.zeros_like(x))

    steps, success, metrics = jax.tree_util.tree_map(masked, (steps, success, metrics))
    return {"step": steps, "valid": valid.astype(jnp.float32), "is_success": success, "metrics": metrics,
            "diverged": diverged}


def _transition(goal: bool) -> Callable:
    """:func:`rollout`'s record of a step: the stored transition, success, scalar metrics and
    the divergence flag."""

    def record(state, extra, nxt):
        final = nxt.info["final_obs"]
        next_obs = {"observation": final["observation"], "achieved_goal": final["achieved_goal"]} if goal else final
        out = {
            "obs": state.obs,
            "action": extra,
            "reward": nxt.reward,
            "terminated": nxt.done,
            "next_obs": next_obs,
        }
        success = nxt.metrics.get("is_success", jnp.zeros_like(nxt.reward))
        metrics = {k: v for k, v in nxt.metrics.items() if k != "is_success" and v.shape == nxt.reward.shape}
        return out, success, metrics, nxt.info["diverged"]

    return record


def episode_values(traj: dict) -> dict:
    """Per env ``[N]`` of a :func:`rollout`: ``success`` (is_success at the episode's last step,
    Fetch convention; 0 for an episode whose physics diverged), ``return`` (undiscounted sum of
    valid rewards), ``length`` (valid steps) and, for each env metric ``m`` of the rollout,
    ``final_m``: its value at the episode's last valid step (0 for an episode that diverged at
    its first step, which has none)."""
    metrics = {**traj.get("metrics", {}), "is_success": traj["is_success"]}  # rollout keeps is_success apart
    step = traj["step"]
    length, ret, finals = first_episode_values(traj["valid"], step["terminated"], step["reward"], metrics)
    success = finals.pop("is_success")
    return {"success": success, "return": ret, "length": length, **{"final_" + k: v for k, v in finals.items()}}


def eval_values(traj: dict) -> dict:
    """:func:`episode_values` that an evaluation reports, per env: all but ``length``."""
    return {k: v for k, v in episode_values(traj).items() if k != "length"}


def episode_stats(traj: dict) -> dict:
    """:func:`episode_values` with ``success`` and ``return`` averaged over envs."""
    values = episode_values(traj)
    return {"success": jnp.mean(values["success"]), "return": jnp.mean(values["return"]), "length": values["length"]}


def evaluate(venv: VecEnv, policy: Callable, controller: Any, key: jax.Array, goal: bool) -> dict:
    """Success rate, mean return and the means of the env's final metrics of ``policy`` (pass
    a deterministic one) over one episode of each of ``venv``'s envs: ``{"eval_success",
    "eval_return", "eval_final_<metric>", ...}`` scalars."""
    values = eval_values(rollout(venv, policy, controller, key, goal))
    return {"eval_" + k: jnp.mean(v) for k, v in values.items()}


def make_episode_fn(venv: VecEnv, policy: Callable, pstate0: Any, *, takes_params: bool = False,
                    trace: bool = False) -> Callable:
    """A jitted ``key -> stats`` running one episode in each of ``venv.num_envs`` envs with a
    per-env ``policy(obs, pstate, key) -> (action, pstate)`` (:data:`PolicyFn`) from ``pstate0``.

    Stats per env, of its first episode, as :func:`episode_values` counts them (its return
    summed step by step): ``success`` (is_success at its final step, the Fetch convention; 0
    for an episode whose physics diverged; only for a task with that metric), ``return`` (sum
    of its rewards, up to a divergence) and ``final_<m>`` for each of the task's other metrics
    ``m`` (e.g. ``final_distance``; at its last finite step). With ``trace`` the stats are
    every metric at every one of the ``T`` control steps instead, ``{m: [T, num_envs]}``.

    With ``takes_params`` the policy is ``policy(params, obs, pstate, key)`` and the result is
    ``(key, params) -> stats``: one compile serves every ``params`` of the same shapes (e.g.
    the seeds of one run, see :func:`rpl_jax.export.load_policy_apply`).
    """
    if takes_params:
        return jax.jit(_episode_runner(venv, policy, pstate0, trace))
    run = _episode_runner(venv, lambda params, obs, s, k: policy(obs, s, k), pstate0, trace)
    return jax.jit(lambda key: run(key, ()))


def _env_record(state, extra, nxt) -> dict:
    """:func:`make_episode_fn`'s record of a step: reward, termination, divergence, metrics."""
    return {"reward": nxt.reward, "done": nxt.done, "diverged": nxt.info["diverged"], "metrics": nxt.metrics}


def _episode_runner(venv: VecEnv, policy: Callable, pstate0: Any, trace: bool) -> Callable:
    n = venv.num_envs

    def run(key, params):
        def batched(obs, pstate, k):
            action, pstate = jax.vmap(policy, in_axes=(None, 0, 0, 0))(params, obs, pstate, jax.random.split(k, n))
            return action, None, pstate

        pstate = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), pstate0)
        steps = run_steps(venv, batched, pstate, key, _env_record)
        if trace:
            return steps["metrics"]
        steps = jax.tree_util.tree_map(lambda x: jnp.swapaxes(x, 0, 1), steps)
        valid = first_episode(steps["done"], steps["diverged"])
        _, ret, finals = first_episode_values(valid, steps["done"], steps["reward"], steps["metrics"], step_order=True)
        return {"return": ret, **{"final_" + k if k != "is_success" else "success": v for k, v in finals.items()}}

    return run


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
    return _summary(results, episodes, venv, compile_and_first, (batches - 1, steady))


def _summary(results: list, episodes: int, venv: VecEnv, first_seconds: float, steady: tuple[int, float]) -> dict:
    """:func:`evaluate_episodes`' means over the first ``episodes`` of the batches' ``results``,
    with the timing: ``steady`` is (batches after the first, their seconds)."""
    stacked = {k: np.concatenate([np.asarray(r[k]) for r in results])[:episodes] for k in results[0]}
    summary = {k if k != "success" else "success_rate": float(np.mean(v)) for k, v in stacked.items()}
    summary.update(episodes=episodes, num_envs=venv.num_envs, first_batch_seconds=first_seconds)
    more, seconds = steady
    if more:
        summary["env_steps_per_second"] = more * venv.num_envs * venv.episode_length / seconds
    return summary
