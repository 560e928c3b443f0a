"""Fixed-horizon rollouts (shared by the collector and the evaluation) and episode statistics.

A rollout resets every env, then scans ``T`` VecEnv steps, so each env contributes exactly
one episode whose steps are aligned with the time axis. Steps after an early termination
belong to an auto-reset episode and are masked out (``valid``). A step whose physics diverged
(``info["diverged"]``, see :mod:`envs.env`) and every later step of its row are masked out
too, and masked steps are zeroed, so no non-finite value reaches the buffer or the normaliser.
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp

from envs.env import VecEnv
from rpl_jax.residual import init_cstate, reset_cstate
from rpl_jax.tracing import batched_like


def rollout(venv: VecEnv, policy: Callable, controller: Any, key: jax.Array, goal: bool) -> dict:
    """One episode per env with ``policy(obs, cstate, key) -> (action, record, cstate)``.

    Returns ``{"step": transitions, "valid", "is_success", "metrics", "diverged"}``, leaves
    ``[N, T, ...]`` where ``step`` holds ``obs``, ``action`` (the residual), ``reward``,
    ``terminated``, ``next_obs`` (for goal tasks only ``observation`` and ``achieved_goal``: the
    goal is per episode), and the policy's ``record`` beyond its action when it is a dict (see
    :func:`rpl_jax.residual.compose`); ``metrics`` holds the env's other per-env scalar metrics (e.g. the
    screw cap's ``mean_abs_torque``); ``step``, ``is_success`` and ``metrics`` are zero where
    not ``valid``; ``diverged`` flags every divergence reset (also in auto-reset tails).
    """
    k_reset, k_steps = jax.random.split(key)
    # Batched from the start under a vmap over runs, so the scan batches its body once.
    state, cstate = batched_like((venv.reset(k_reset), init_cstate(controller, venv.num_envs)), key)

    def step(carry, k):
        state, cstate = carry
        action, record, cstate = policy(state.obs, cstate, k)
        nxt = venv.step(state, action)
        final = nxt.info["final_obs"]
        next_obs = {"observation": final["observation"], "achieved_goal": final["achieved_goal"]} if goal else final
        out = {
            "obs": state.obs,
            **(record if isinstance(record, dict) else {"action": record}),
            "reward": nxt.reward,
            "terminated": nxt.done,
            "next_obs": next_obs,
        }
        success = nxt.metrics.get("is_success", jnp.zeros_like(nxt.reward))
        metrics = {k: v for k, v in nxt.metrics.items() if k != "is_success" and v.shape == nxt.reward.shape}
        cstate = reset_cstate(controller, cstate, nxt.info["episode_end"])
        return (nxt, cstate), (out, success, metrics, nxt.info["diverged"])

    keys = jax.random.split(k_steps, venv.episode_length)
    _, scanned = jax.lax.scan(step, (state, cstate), keys)
    steps, success, metrics, diverged = jax.tree_util.tree_map(lambda x: jnp.swapaxes(x, 0, 1), scanned)
    # A step is valid while no earlier step of the row terminated and none up to it diverged.
    done_before = jnp.cumsum(steps["terminated"], axis=1) - steps["terminated"]
    valid = (done_before == 0) & (jnp.cumsum(diverged, axis=1) == 0)

    def masked(x):
        return jnp.where(jnp.reshape(valid, valid.shape + (1,) * (x.ndim - 2)), x, jnp.zeros_like(x))

    steps, success, metrics = jax.tree_util.tree_map(masked, (steps, success, metrics))
    return {"step": steps, "valid": valid.astype(jnp.float32), "is_success": success, "metrics": metrics,
            "diverged": diverged}


def episode_values(traj: dict) -> dict:
    """Per env ``[N]``: ``success`` (is_success at the episode's last step, Fetch convention;
    0 for an episode whose physics diverged), ``return`` (undiscounted sum of valid rewards),
    ``length`` (valid steps) and, for each env metric ``m`` of the rollout, ``final_m``: its
    value at the episode's last valid step (0 for an episode that diverged at its first step,
    which has none)."""
    length = jnp.sum(traj["valid"], axis=1).astype(jnp.int32)
    last_index = jnp.maximum(length - 1, 0)[:, None]

    def final(x):
        return jnp.where(length > 0, jnp.take_along_axis(x, last_index, axis=1)[:, 0], 0.0)

    # An episode shorter than T that did not terminate was cut by a divergence: a failure.
    terminated = jnp.sum(traj["step"]["terminated"] * traj["valid"], axis=1) > 0
    diverged = (length < traj["valid"].shape[1]) & ~terminated
    ret = jnp.sum(traj["step"]["reward"] * traj["valid"], axis=1)
    finals = {"final_" + k: final(v) for k, v in traj.get("metrics", {}).items()}
    success = jnp.where(diverged, 0.0, final(traj["is_success"]))
    return {"success": success, "return": ret, "length": length, **finals}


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
