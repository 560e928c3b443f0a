"""The environment contract: single-instance pure tasks and a vectorising wrapper.

A task implements ``reset(key) -> EnvState`` and ``step(state, action) -> EnvState`` for ONE
environment, purely (no Python-side mutable state reachable from traced code). Vectorisation,
the episode horizon and auto-reset live in :class:`VecEnv`, never inside a task.

Goal-conditioned tasks return ``obs = {"observation", "achieved_goal", "desired_goal"}`` and
provide a pure, broadcasting ``compute_reward(achieved_goal, desired_goal)`` and
``is_success(achieved_goal, desired_goal)``: HER recomputes rewards with it on relabelled goals.
A task whose reward also has goal-free terms (an action penalty) sets
``goal_free_reward = True`` and reports their sum as ``metrics["goal_free_reward"]``: the
stored reward is then
``compute_reward(achieved_goal, desired_goal) + goal_free_reward``, and HER keeps that part.

Auto-reset convention (what the learner sees after ``VecEnv.step``):

- ``reward``, ``done`` (= terminated), ``truncated`` and ``metrics`` belong to the transition
  that was just taken;
- ``info["final_obs"]`` is that transition's next observation (the finished episode's final
  observation when the episode ended);
- ``obs`` is the observation the policy acts on next: the new episode's first observation
  where the episode ended, else equal to ``info["final_obs"]``.

Divergence: an env whose step leaves non-finite physics (``qpos`` / ``qvel`` of an
``mjx.Data``, every float leaf of any other ``data``), observation or reward, or physics or an
observation beyond the task's finite bound (``Env.divergence_bound``, :data:`DIVERGENCE_BOUND`
in absolute value by default: a simulation that blows up passes through huge finite values
first), is reset like an ended episode (``info["episode_end"]`` = 1, neither ``done`` nor
``truncated``) and flagged with ``info["diverged"]`` = 1; that transition's reward and
``final_obs`` are the diverged ones, so a learner must drop it (``rpl_jax.rollout.rollout``
does; training counts these resets as ``nan_resets``).

Tasks are vmapped with the axis name :data:`ENV_AXIS`: ``jax.lax.axis_index(ENV_AXIS)`` is an
env's index in its batch (tests use it to inject faults into chosen envs).

The auto-reset is a ``lax.cond`` on "some env ended", so the batched reset runs only at the
steps where one did (once an episode). Under a ``jax.vmap`` of whole runs (the seeds of
``rpl_jax.train``) that predicate is batched and the cond would become a select, resetting
every env at every step: so when the axis :data:`RUN_AXIS` is bound, the predicate is taken
over all runs of the call, which keeps the cond (a run with no ended env keeps its state).
"""

from __future__ import annotations

import abc
import math
from typing import Any, Mapping

import jax
import jax.numpy as jnp
from flax import struct

from envs.validation import check_positive_int

# Keys of ``EnvState.info`` owned by VecEnv; tasks must not use them.
WRAPPER_INFO_KEYS = ("t", "rng", "final_obs", "episode_end", "diverged")
# vmap axis name of the env batch (see the module docstring).
ENV_AXIS = "env"
# vmap axis name of the runs (seeds, sweep points) that one training call steps together.
RUN_AXIS = "runs"
# Largest |value| of a physics or observation entry before an env counts as diverged (see the
# module docstring): far above any position (m), velocity (m/s, rad/s) or force (N) of these
# tasks, far below the float32 overflow that follows a blow-up. A task may set its own
# ``divergence_bound``.
DIVERGENCE_BOUND = 1e6


def vmap_runs(fn, in_axes=0, out_axes=0):
    """``jax.vmap(fn)`` over the runs of one call (seeds, sweep points), with the axis name
    :data:`RUN_AXIS` bound. Every vmap over whole runs must bind it: without it the
    auto-reset's cond becomes a select and every env is reset at every control step (see the
    module docstring)."""
    return jax.vmap(fn, in_axes=in_axes, out_axes=out_axes, axis_name=RUN_AXIS)


def any_over_runs(pred: jax.Array) -> jax.Array:
    """``pred`` (a boolean scalar) or-ed over :data:`RUN_AXIS` when that axis is bound (the
    result is then unbatched, so a ``lax.cond`` on it stays a cond), else ``pred`` itself."""
    try:
        return jax.lax.pmax(pred.astype(jnp.int32), RUN_AXIS) > 0
    except NameError:  # not under the runs' vmap
        return pred


@struct.dataclass
class EnvState:
    """State of one environment (or, under VecEnv, a batch of them along axis 0).

    Attributes:
      data: the physics state (``mjx.Data`` for MJX tasks; any pytree for analytic tasks).
      obs: ``{"observation": [obs_dim], "achieved_goal": [g], "desired_goal": [g]}`` for
        goal-conditioned tasks, else a flat ``[obs_dim]`` array.
      reward: scalar float32 reward of the last transition.
      done: scalar float32, 1.0 when the last transition TERMINATED the episode (no bootstrap).
      truncated: scalar float32, 1.0 when the episode was cut by the time limit (bootstrap).
      metrics: named float32 scalars of the last transition (``is_success``, reward terms...).
      info: task bookkeeping (goal, per-episode randomised parameters, ...) plus the wrapper's
        keys in ``WRAPPER_INFO_KEYS``.
    """

    data: Any
    obs: Any
    reward: jax.Array
    done: jax.Array
    truncated: jax.Array
    metrics: dict = struct.field(default_factory=dict)
    info: dict = struct.field(default_factory=dict)


class Env(abc.ABC):
    """A single-instance, pure task. Subclasses set the attributes below in ``__init__``.

    Attributes:
      action_size: number of action dimensions, actions live in [-1, 1].
      episode_length: fixed horizon T applied by VecEnv (truncation, not termination).
      goal_conditioned: whether ``obs`` is the goal dict and ``compute_reward`` exists.
      relabelable: whether the stored reward's goal part is ``compute_reward(achieved,
        desired)`` of that step alone and the episode never terminates on the goal, so HER may
        relabel it (HER recomputes the reward, not ``terminated``); False where the reward
        depends on the episode's history or a goal's success ends the episode (training then
        requires ``train.her.strategy: none``).
      reward_bounds: the closed range ``(low, high)`` of every step's reward (relabelled ones
        included), ``(-inf, inf)`` where the task does not bound it. A learner clips its
        critic's TD targets to the discounted value range it implies,
        ``[low / (1 - gamma), high / (1 - gamma)]``: a critic then never targets a return the
        task cannot give.
    """

    action_size: int
    episode_length: int
    goal_conditioned: bool = True
    # True when the reward has goal-free terms reported as metrics["goal_free_reward"].
    goal_free_reward: bool = False
    relabelable: bool = True
    dt: float = 0.04
    # |physics| or |observation| above this counts as a divergence (module docstring).
    divergence_bound: float = DIVERGENCE_BOUND
    reward_bounds: tuple[float, float] = (-math.inf, math.inf)

    @abc.abstractmethod
    def reset(self, key: jax.Array) -> EnvState:
        """Samples a new episode (randomisation included) from ``key``."""

    @abc.abstractmethod
    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        """Advances one control step. ``action``: ``[action_size]`` in [-1, 1]."""

    def observation_spec(self) -> dict[str, tuple[int, ...]]:
        """Shapes of one env's observation leaves (the goal dict keys for goal tasks)."""
        raise NotImplementedError

    def compute_reward(self, achieved_goal: jax.Array, desired_goal: jax.Array) -> jax.Array:
        """Pure reward from goals; broadcasts over leading axes ``[..., g] -> [...]``."""
        raise NotImplementedError

    def is_success(self, achieved_goal: jax.Array, desired_goal: jax.Array) -> jax.Array:
        """Float32 1.0 where the goal is reached; broadcasts like ``compute_reward``."""
        raise NotImplementedError

    @property
    def unwrapped(self) -> "Env":
        return self


def _where_tree(mask: jax.Array, a: Any, b: Any) -> Any:
    """Per-env select between two batched pytrees; ``mask`` is ``[N]``."""

    def sel(x, y):
        m = jnp.reshape(mask, mask.shape + (1,) * (x.ndim - mask.ndim))
        return jnp.where(m, x, y)

    return jax.tree_util.tree_map(sel, a, b)


def finite_mask(state: EnvState, bound: float = math.inf) -> jax.Array:
    """``[N]`` bool: the physics (``qpos`` and ``qvel`` when ``data`` has them, else every
    float leaf of ``data``), observation and reward of each env of a batch are finite, and the
    physics and observation within ``bound`` in absolute value."""
    data = state.data
    physics = (data.qpos, data.qvel) if hasattr(data, "qpos") and hasattr(data, "qvel") else data
    n = state.reward.shape[0]
    ok = jnp.ones((n,), bool)
    for x in jax.tree_util.tree_leaves((physics, state.obs, state.reward)):
        if jnp.issubdtype(x.dtype, jnp.inexact):
            ok = ok & jnp.all(jnp.isfinite(jnp.reshape(x, (n, -1))), axis=1)
    if math.isfinite(bound):
        for x in jax.tree_util.tree_leaves((physics, state.obs)):
            if jnp.issubdtype(x.dtype, jnp.inexact):
                ok = ok & jnp.all(jnp.abs(jnp.reshape(x, (n, -1))) <= bound, axis=1)
    return ok


class VecEnv:
    """Vectorises a single-instance :class:`Env` over ``num_envs`` with a fixed horizon.

    ``reset(key)`` and ``step(state, action)`` are pure and jittable; states carry the batch
    on axis 0. An episode ends when the task terminates (``done``) or after
    ``episode_length`` steps (``truncated``, unless it also terminated); finished envs are
    reset with fresh keys from their own stream, and ``info["final_obs"]`` keeps the finished
    episode's final observation for the learner; diverged envs are reset and flagged (see the
    module docstring).
    """

    def __init__(self, env: Env, num_envs: int, episode_length: int | None = None):
        self.env = env
        self.num_envs = check_positive_int("num_envs", num_envs)
        self.episode_length = check_positive_int(
            "episode_length", env.episode_length if episode_length is None else episode_length
        )
        self.action_size = env.action_size

    @property
    def unwrapped(self) -> Env:
        return self.env

    def _check_action(self, action: jax.Array) -> None:
        expected = (self.num_envs, self.action_size)
        if tuple(jnp.shape(action)) != expected:
            raise ValueError(
                f"action has shape {tuple(jnp.shape(action))}, expected {expected} "
                f"(num_envs, action_size)"
            )

    def reset(self, key: jax.Array) -> EnvState:
        stream, first = jax.vmap(lambda k: tuple(jax.random.split(k)))(
            jax.random.split(key, self.num_envs)
        )
        state = jax.vmap(self.env.reset, axis_name=ENV_AXIS)(first)
        clash = set(state.info) & set(WRAPPER_INFO_KEYS)
        if clash:
            raise ValueError(f"task info uses keys reserved for VecEnv: {sorted(clash)}")
        info = dict(state.info)
        info["t"] = jnp.zeros((self.num_envs,), jnp.int32)
        info["rng"] = stream
        info["final_obs"] = state.obs
        info["episode_end"] = jnp.zeros((self.num_envs,), jnp.float32)
        info["diverged"] = jnp.zeros((self.num_envs,), jnp.float32)
        return state.replace(info=info)

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        self._check_action(action)
        wrapper = {k: state.info[k] for k in WRAPPER_INFO_KEYS}
        task_info = {k: v for k, v in state.info.items() if k not in WRAPPER_INFO_KEYS}
        nxt = jax.vmap(self.env.step, axis_name=ENV_AXIS)(state.replace(info=task_info), action)

        t = wrapper["t"] + 1
        terminated = nxt.done > 0
        diverged = ~finite_mask(nxt, getattr(self.env, "divergence_bound", DIVERGENCE_BOUND))
        time_limit = (t >= self.episode_length) & ~terminated & ~diverged
        end = terminated | time_limit | diverged
        truncated = time_limit.astype(jnp.float32)

        split = jax.vmap(lambda k: tuple(jax.random.split(k)))(wrapper["rng"])
        stream, reset_keys = split

        def do_reset(_):
            fresh = jax.vmap(self.env.reset, axis_name=ENV_AXIS)(reset_keys)
            return _where_tree(end, (fresh.data, fresh.obs, fresh.info), (nxt.data, nxt.obs, nxt.info))

        def keep(_):
            return nxt.data, nxt.obs, nxt.info

        # Resets are rare (once per episode): skip the whole batched reset when no env ended
        # (in any run of the call: see the module docstring).
        data, obs, info = jax.lax.cond(any_over_runs(jnp.any(end)), do_reset, keep, None)
        info = dict(info)
        info["t"] = jnp.where(end, 0, t).astype(jnp.int32)
        info["rng"] = stream
        info["final_obs"] = nxt.obs
        info["episode_end"] = end.astype(jnp.float32)
        info["diverged"] = diverged.astype(jnp.float32)
        return EnvState(
            data=data,
            obs=obs,
            reward=nxt.reward,
            done=nxt.done,
            truncated=jnp.maximum(nxt.truncated, truncated),
            metrics=nxt.metrics,
            info=info,
        )


def flatten_obs(obs: Mapping[str, jax.Array] | jax.Array) -> jax.Array:
    """Concatenates a goal observation as ``[observation, desired_goal]`` (policy input)."""
    if isinstance(obs, Mapping):
        return jnp.concatenate([obs["observation"], obs["desired_goal"]], axis=-1)
    return obs
