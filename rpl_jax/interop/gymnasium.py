"""rpl_jax tasks as Gymnasium environments (gymnasium >= 1.1; extra ``rpl_jax[gymnasium]``).

  import gymnasium as gym
  import rpl_jax.interop.gymnasium  # registers the ids (or gym.make("rpl_jax.interop.gymnasium:rpl_jax/FetchReach-v0"))
  envs = gym.make_vec("rpl_jax/FetchPush-v0", num_envs=256)   # GymVectorEnv: one jitted MJX batch
  env = gym.make("rpl_jax/FetchReach-v0")                      # GymEnv: one env

- :class:`GymVectorEnv`: a ``gymnasium.vector.VectorEnv`` whose ``reset`` / ``step`` are
  rpl_jax's jitted ``VecEnv`` (all envs in one XLA call; NumPy in and out, one host transfer
  a step). Auto-reset is ``AutoresetMode.SAME_STEP`` (``metadata["autoreset_mode"]``), which
  is what ``VecEnv`` does: the step that ends an episode returns the NEW episode's first
  observation, and the finished episode's last one is in ``info["final_obs"]`` (an object array,
  ``None`` where the env did not end, mask ``info["_final_obs"]``), its metrics in
  ``info["final_info"]`` (mask ``info["_final_info"]``), as gymnasium's ``SyncVectorEnv`` in
  that mode.
- :class:`GymEnv`: a single ``gymnasium.Env`` (no auto-reset: ``truncated`` at the horizon, the
  caller resets); passes ``gymnasium.utils.env_checker.check_env``. It has
  gymnasium-robotics' goal-env ``compute_reward(achieved_goal, desired_goal, info)``, the form
  SB3's ``HerReplayBuffer`` calls.

Spaces: goal tasks observe ``Dict(achieved_goal, desired_goal, observation)`` of float32
``Box``es (unbounded), others a float32 ``Box``; actions ``Box(-1, 1, (action_size,), float32)``.
Rewards are float32 arrays (a Python float for :class:`GymEnv`), terminations and truncations
bool arrays. ``info`` holds the task's metrics of the step (``is_success``, ``distance``, ...;
each with its all-true ``_key`` mask) and ``diverged``.

Episodes: the task's horizon (``episode_length``, overridable) truncates; a task may terminate
(``done``). Divergence (``VecEnv``'s rule: physics, observation or reward not finite, or beyond the task's
``divergence_bound`` where it has one): such a step is reported
``truncated`` with ``info["diverged"]`` True (its reward and final observation are the
non-finite ones: drop that transition); the vector env resets it in the same step like any
ended episode.

Seeding: ``reset(seed=s)`` draws the batch from ``jax.random.PRNGKey(s)`` (the same seed, the
same episodes, auto-resets included: each env keeps its own key stream); ``reset()`` without a
seed continues from the env's key stream (its first seed from ``np_random``). One int seeds the
whole batch; per-env seed lists are refused. ``options={"reset_mask": mask}`` resets only the
masked envs of the vector env.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
    from gymnasium.vector import AutoresetMode
    from gymnasium.vector.utils import batch_space
except ImportError as e:  # pragma: no cover - exercised where the extra is absent
    raise ImportError(
        f"rpl_jax.interop.gymnasium needs gymnasium ({e}): pip install 'rpl_jax[gymnasium]' (gymnasium>=1.1)"
    ) from None

import envs as _tasks
from envs.env import Env as Task
from envs.env import VecEnv, _where_tree
from rpl_jax.interop import GOAL_KEYS, goal_sizes, step_ok

# Registered ids: f"{NAMESPACE}/{task}-v{VERSION}".
NAMESPACE = "rpl_jax"
VERSION = 0


def env_id(name: str) -> str:
    """The Gymnasium id of task ``name``: ``rpl_jax/<Task>-v0``."""
    return f"{NAMESPACE}/{name}-v{VERSION}"


def _build(task: str | Task, overrides: dict) -> Task:
    if isinstance(task, str):
        return _tasks.make(task, **overrides)
    if overrides:
        raise TypeError(f"task overrides {sorted(overrides)} need a task name, not a built task")
    return task


def _spaces(task: Task) -> tuple[spaces.Space, spaces.Box]:
    spec = task.observation_spec()
    box = lambda n: spaces.Box(-np.inf, np.inf, (n,), np.float32)  # noqa: E731
    if task.goal_conditioned:
        obs_space = spaces.Dict({k: box(n) for k, n in goal_sizes(spec).items()})
    else:
        (shape,) = spec.values()
        obs_space = box(int(shape[0]))
    return obs_space, spaces.Box(-1.0, 1.0, (int(task.action_size),), np.float32)


def _seed_key(seed: Any) -> jax.Array:
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be one int (it seeds every env of the batch) or None, got {seed!r}")
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    return jax.random.PRNGKey(int(seed))


class _GoalEnvBase:
    """What both adapters share: the task and its current state, and gymnasium-robotics'
    goal-env reward, NumPy in and out, broadcasting over leading axes."""

    _task: Task
    _state: Any

    @property
    def task(self) -> Task:
        """The rpl_jax task (``envs.make``'s)."""
        return self._task

    @property
    def state(self):
        """The current ``envs.env.EnvState`` (device arrays; the vector env's has the env axis)."""
        return self._state

    def _init_reward(self) -> None:
        self._reward_fn = jax.jit(self._task.compute_reward) if self._task.goal_conditioned else None
        self._success_fn = jax.jit(self._task.is_success) if self._task.goal_conditioned else None

    def compute_reward(self, achieved_goal, desired_goal, info=None) -> np.ndarray:
        """The task's reward of ``achieved_goal`` for ``desired_goal`` (``[..., g]`` -> ``[...]``,
        float32), as HER buffers call it on relabelled goals.

        Where the task's reward also has goal-free terms (``task.goal_free_reward``: ScrewCap's
        torque penalty), they are added from ``info["goal_free_reward"]``: ``info`` is then the
        step's info dict (arrays) or a sequence of per-transition info dicts (SB3's form);
        otherwise ``info`` is ignored. Relabelling is sound only where ``task.relabelable``."""
        if self._reward_fn is None:
            raise ValueError(f"{type(self._task).__name__} is not goal-conditioned: it has no compute_reward")
        r = np.array(self._reward_fn(jnp.asarray(achieved_goal, jnp.float32),
                                      jnp.asarray(desired_goal, jnp.float32)))
        if getattr(self._task, "goal_free_reward", False):
            r = r + self._goal_free(info, r.shape)
        return r

    def is_success(self, achieved_goal, desired_goal) -> np.ndarray:
        """The task's success (1.0 / 0.0, float32), broadcasting like ``compute_reward``."""
        if self._success_fn is None:
            raise ValueError(f"{type(self._task).__name__} is not goal-conditioned")
        return np.array(self._success_fn(jnp.asarray(achieved_goal, jnp.float32),
                                          jnp.asarray(desired_goal, jnp.float32)))

    @staticmethod
    def _goal_free(info, shape) -> np.ndarray:
        if isinstance(info, Mapping):
            if "goal_free_reward" not in info:
                raise ValueError("this task's reward has goal-free terms: compute_reward needs "
                                 "info['goal_free_reward'] (the step's info carries it)")
            term = np.asarray(info["goal_free_reward"], np.float32)
        elif isinstance(info, (Sequence, np.ndarray)) and not isinstance(info, str):
            flat = list(np.asarray(info, dtype=object).reshape(-1))
            try:
                term = np.asarray([i["goal_free_reward"] for i in flat], np.float32).reshape(np.shape(info))
            except (KeyError, TypeError) as e:
                raise ValueError("this task's reward has goal-free terms: every info dict passed to "
                                 "compute_reward needs 'goal_free_reward'") from e
        else:
            raise ValueError("this task's reward has goal-free terms: compute_reward needs the steps' "
                             f"info (a dict or a sequence of dicts) with 'goal_free_reward', got {type(info).__name__}")
        return np.broadcast_to(term, shape)


class GymVectorEnv(_GoalEnvBase, gymnasium.vector.VectorEnv):
    """``num_envs`` copies of a task in one jitted MJX batch (module docstring).

    Args:
      task: a task name of ``envs.names()`` or a built task.
      num_envs: batch size.
      episode_length: horizon (default: the task's); ``max_episode_steps`` is an alias.
      **overrides: task config overrides (``envs.make(task, **overrides)``).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, task: str | Task = "FetchReach", num_envs: int = 16, episode_length: int | None = None,
                 max_episode_steps: int | None = None, **overrides: Any):
        if episode_length is not None and max_episode_steps is not None and episode_length != max_episode_steps:
            raise ValueError(f"episode_length ({episode_length}) and max_episode_steps ({max_episode_steps}) differ")
        self._task = _build(task, overrides)
        self._vec = VecEnv(self._task, num_envs, episode_length if episode_length is not None else max_episode_steps)
        self.num_envs = self._vec.num_envs
        self.episode_length = self._vec.episode_length
        self.goal_conditioned = bool(self._task.goal_conditioned)
        self.single_observation_space, self.single_action_space = _spaces(self._task)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._reset_fn = jax.jit(self._vec.reset)
        self._step_fn = jax.jit(self._vec.step)
        self._masked_reset_fn = jax.jit(
            lambda state, key, mask: _where_tree(mask, self._vec.reset(key), state))
        self._init_reward()
        self._key: jax.Array | None = None
        self._state = None

    def _next_key(self, seed) -> jax.Array:
        if seed is not None:
            self._key = _seed_key(seed)
        elif self._key is None:
            self._key = jax.random.PRNGKey(int(self.np_random.integers(0, 2**31 - 1)))
        self._key, key = jax.random.split(self._key)
        return key

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            _seed_key(seed)  # validates: one int >= 0
            seed = int(seed)
        super().reset(seed=seed)
        key = self._next_key(seed)
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if options:
            raise ValueError(f"unknown reset options {sorted(options)} (supported: 'reset_mask')")
        if mask is None or self._state is None:
            if mask is not None and not np.all(mask):
                raise ValueError("reset_mask needs a batch to keep: call reset() once without it first")
            self._state = self._reset_fn(key)
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise ValueError(f"reset_mask must be a bool array of shape ({self.num_envs},), "
                                 f"got {mask.dtype} {mask.shape}")
            self._state = self._masked_reset_fn(self._state, key, jnp.asarray(mask))
        obs, metrics = jax.device_get((self._state.obs, self._state.metrics))
        return self._np_obs(obs), self._metrics_info(metrics)

    def step(self, actions):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(actions, np.float32)
        if a.shape != (self.num_envs, self._vec.action_size):
            raise ValueError(f"actions have shape {a.shape}, expected {(self.num_envs, self._vec.action_size)}")
        self._state = self._step_fn(self._state, jnp.asarray(a))
        s = self._state
        obs, reward, done, trunc, metrics, final_obs, end, diverged = jax.device_get(
            (s.obs, s.reward, s.done, s.truncated, s.metrics, s.info["final_obs"], s.info["episode_end"],
             s.info["diverged"]))
        terminated = np.asarray(done) > 0
        diverged = np.asarray(diverged) > 0
        truncated = (np.asarray(trunc) > 0) | diverged
        info = self._metrics_info(metrics)
        info["diverged"] = diverged
        info["_diverged"] = np.ones(self.num_envs, bool)
        ended = np.asarray(end) > 0
        if ended.any():
            final = np.full(self.num_envs, None, dtype=object)
            final_obs = self._np_obs(final_obs)
            for i in np.flatnonzero(ended):
                final[i] = ({k: v[i] for k, v in final_obs.items()} if isinstance(final_obs, dict)
                            else final_obs[i])
            info["final_obs"], info["_final_obs"] = final, ended
            final_info = {}
            for k, v in metrics.items():
                final_info[k], final_info["_" + k] = np.array(v), ended.copy()
            final_info["diverged"], final_info["_diverged"] = diverged, ended.copy()
            info["final_info"], info["_final_info"] = final_info, ended.copy()
        return self._np_obs(obs), np.array(reward, np.float32), terminated, truncated, info

    def _np_obs(self, obs):
        if isinstance(obs, Mapping):
            return {k: np.array(obs[k], np.float32) for k in GOAL_KEYS}
        return np.array(obs, np.float32)

    def _metrics_info(self, metrics) -> dict:
        info = {}
        for k, v in metrics.items():
            info[k] = np.array(v)
            info["_" + k] = np.ones(self.num_envs, bool)
        return info

    def __repr__(self) -> str:
        return f"GymVectorEnv({type(self._task).__name__}, num_envs={self.num_envs})"


class GymEnv(_GoalEnvBase, gymnasium.Env):
    """One env of a task (module docstring): no auto-reset, ``truncated`` at the horizon.

    Args:
      task: a task name of ``envs.names()`` or a built task.
      episode_length: horizon (default: the task's); ``max_episode_steps`` is an alias.
      render_mode: only ``None`` (rendering: ``rpl-jax render``).
      **overrides: task config overrides (``envs.make(task, **overrides)``).
    """

    metadata = {"render_modes": []}

    def __init__(self, task: str | Task = "FetchReach", episode_length: int | None = None,
                 max_episode_steps: int | None = None, render_mode: str | None = None, **overrides: Any):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported (render_modes: [])")
        if episode_length is not None and max_episode_steps is not None and episode_length != max_episode_steps:
            raise ValueError(f"episode_length ({episode_length}) and max_episode_steps ({max_episode_steps}) differ")
        self._task = _build(task, overrides)
        horizon = episode_length if episode_length is not None else max_episode_steps
        # VecEnv validates the horizon the same way the vector env does.
        self.episode_length = VecEnv(self._task, 1, horizon).episode_length
        self.goal_conditioned = bool(self._task.goal_conditioned)
        self.observation_space, self.action_space = _spaces(self._task)
        self.render_mode = None
        self._reset_fn = jax.jit(self._task.reset)

        def step(state, action):
            nxt = self._task.step(state, action)
            return nxt, step_ok(self._task, nxt.data, nxt.obs, nxt.reward)

        self._step_fn = jax.jit(step)
        self._init_reward()
        self._key: jax.Array | None = None
        self._state = None
        self._t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._key = _seed_key(seed)
            seed = int(seed)
        super().reset(seed=seed)
        if options:
            raise ValueError(f"unknown reset options {sorted(options)} (none are supported)")
        if seed is None and self._key is None:
            self._key = jax.random.PRNGKey(int(self.np_random.integers(0, 2**31 - 1)))
        self._key, key = jax.random.split(self._key)
        self._state = self._reset_fn(key)
        self._t = 0
        obs, metrics = jax.device_get((self._state.obs, self._state.metrics))
        return self._np_obs(obs), {k: np.asarray(v).item() for k, v in metrics.items()}

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, np.float32)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action has shape {a.shape}, expected {self.action_space.shape}")
        self._state, ok = self._step_fn(self._state, jnp.asarray(a))
        self._t += 1
        obs, reward, done, trunc, metrics, ok = jax.device_get(
            (self._state.obs, self._state.reward, self._state.done, self._state.truncated, self._state.metrics, ok))
        diverged = not bool(ok)
        terminated = bool(done > 0) and not diverged
        truncated = (self._t >= self.episode_length or bool(trunc > 0) or diverged) and not terminated
        info = {k: np.asarray(v).item() for k, v in metrics.items()}
        info["diverged"] = diverged
        return self._np_obs(obs), float(reward), terminated, truncated, info

    def _np_obs(self, obs):
        if isinstance(obs, Mapping):
            return {k: np.array(obs[k], np.float32) for k in GOAL_KEYS}
        return np.array(obs, np.float32)

    def __repr__(self) -> str:
        return f"GymEnv({type(self._task).__name__})"


def register(names: list[str] | None = None) -> list[str]:
    """Registers tasks (default: every one of ``envs.names()``) with ``gymnasium.register`` as
    ``rpl_jax/<Task>-v0`` (entry point :class:`GymEnv`, vector entry point
    :class:`GymVectorEnv`, kwargs ``{"task": <Task>}``); returns the ids. Idempotent. No
    ``max_episode_steps``: the envs truncate at their own horizon (``episode_length=`` to
    change it)."""
    out = []
    for name in _tasks.names() if names is None else names:
        _tasks.check_name(name)
        i = env_id(name)
        if i not in gymnasium.registry:
            gymnasium.register(id=i, entry_point=f"{__name__}:GymEnv", vector_entry_point=f"{__name__}:GymVectorEnv",
                               kwargs={"task": name})
        out.append(i)
    return out


REGISTERED = register()

__all__ = ["GymVectorEnv", "GymEnv", "register", "env_id", "REGISTERED", "NAMESPACE", "VERSION"]
