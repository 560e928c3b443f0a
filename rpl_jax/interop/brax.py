"""Every rpl_jax task as a ``brax.envs.Env`` (brax 0.14.2; extra ``rpl_jax[brax]``).

  from rpl_jax.interop import brax as rpl_brax
  env = rpl_brax.BraxEnv("FetchPush", reward_type="dense")     # or brax.envs.get_environment("rpl_jax_FetchPush")
  state = jax.jit(env.reset)(jax.random.PRNGKey(0))            # one env, like any brax Env
  train_env = rpl_brax.wrap(env, episode_length=env.episode_length)   # vmap, horizon, fresh auto-reset

The adapter runs the task's own ``reset`` / ``step`` (the same physics, goals, randomisation
and reward as rpl_jax's learners see), one env per call; batching, the horizon and auto-reset
are brax's wrappers' (``brax.envs.training.wrap``) or :func:`wrap`'s. docs/interop.md has
the details; in short:

- ``State.pipeline_state`` is a :class:`TaskData`: an ``mjx.Data`` (the physics, every field
  of it) that also carries the task's observation dict, its ``EnvState.info`` (goal,
  per-episode parameters, episode counters) and the step count ``t`` since the reset. brax's
  wrappers restore or replace ``pipeline_state`` and ``obs`` whole when they reset an env, so
  the whole episode state goes with them.
- ``State.obs``: goal tasks' observation dicts flattened in
  :data:`rpl_jax.interop.GOAL_KEYS` order (``[achieved_goal, desired_goal, observation]``,
  gymnasium's flatten order); :meth:`BraxEnv.unflatten_obs` gives the dict back.
  ``flatten_obs=False`` keeps the dict (``observation_size`` is then a dict of shapes).
- ``State.reward`` / ``done``: the task's (``done`` = terminated; the time limit is
  ``EpisodeWrapper``'s truncation). ``State.metrics``: the task's metrics, plus
  ``diverged``.
- Divergence (``end_on_divergence``, default on): a step that diverges by ``VecEnv``'s rule
  (physics ``qpos``/``qvel``, observation or reward not finite, or beyond the task's
  ``divergence_bound`` where it has one) ends the episode (``done`` = 1) with observation,
  reward and metrics zeroed and ``metrics["diverged"]`` = 1, so brax's auto-reset replaces the
  env and no NaN reaches a replay buffer or normaliser. (rpl_jax's ``VecEnv`` resets such an
  env too; its learners drop that transition, which brax's trainers cannot.)

Resets: brax's stock ``AutoResetWrapper`` returns a finished env to ITS FIRST reset state (the
same goal and object layout every episode); :func:`wrap` (a drop-in ``wrap_env_fn`` for
brax's trainers) draws a fresh episode from a per-env key stream instead, as rpl_jax's
``VecEnv`` does.

:func:`register` (run on import) adds every task of ``envs.names()`` to brax's registry as
``rpl_jax_<Task>`` (``brax.envs.get_environment("rpl_jax_FetchPush", **task_overrides)``).

brax 0.14.2's trainers (``brax.training.agents.*.train``) call ``jax.device_put_replicated``,
which JAX 0.10 removed; this module does not put it back (docs/interop.md says what to do).
"""

# No ``from __future__ import annotations``: mjx's dataclasses pick their pytree children from
# the field annotations' real types (TaskData below).

import dataclasses
from typing import Any, Callable, Dict, Optional, Union

import jax
import jax.numpy as jnp

from envs.mjx_quiet import mjx  # first: mujoco.mjx prints its Warp probe on stdout otherwise

try:
    import brax.envs as brax_envs
    from brax.envs import base as brax_base
    from brax.envs.wrappers import training as brax_training
except ImportError as e:  # pragma: no cover - exercised where the extra is absent
    raise ImportError(
        f"rpl_jax.interop.brax needs brax ({e}): pip install 'rpl_jax[brax]' (brax==0.14.2)"
    ) from None

import envs as _tasks
from envs.env import Env as Task
from envs.env import EnvState
from rpl_jax.interop import GOAL_KEYS, flatten_goal_obs, goal_sizes, step_ok, unflatten_goal_obs

# Registered names: NAME_PREFIX + task name (brax's registry takes any string; this one is also
# safe in file names and command-line flags).
NAME_PREFIX = "rpl_jax_"

_DATA_FIELDS = tuple(f.name for f in dataclasses.fields(mjx.Data))


class TaskData(mjx.Data):
    """``mjx.Data`` plus the task's episode state: what ``State.pipeline_state`` holds.

    Attributes (beyond every ``mjx.Data`` field):
      task_obs: the task's own observation (the goal dict for goal tasks).
      task_info: the task's ``EnvState.info`` (goal, per-episode parameters, counters).
      t: int32 control steps since the episode's reset.
    """

    task_obs: Union[jax.Array, Dict[str, jax.Array]]
    task_info: Dict[str, jax.Array]
    t: jax.Array

    @classmethod
    def of(cls, data: mjx.Data, obs: Any, info: dict, t: jax.Array) -> "TaskData":
        return cls(**{n: getattr(data, n) for n in _DATA_FIELDS}, task_obs=obs, task_info=dict(info), t=t)

    @property
    def physics(self) -> mjx.Data:
        """The plain ``mjx.Data`` (what the task's ``step`` takes)."""
        return mjx.Data(**{n: getattr(self, n) for n in _DATA_FIELDS})


class BraxEnv(brax_base.Env):
    """A ``brax.envs.Env`` over one rpl_jax task (module docstring).

    Args:
      task: a task name of ``envs.names()`` or a built task (an ``envs.env.Env`` whose
        ``data`` is an ``mjx.Data``); registered subclasses fix the name.
      flatten_obs: flatten goal observations into one vector (module docstring).
      end_on_divergence: end an episode whose step is not finite (module docstring).
      **overrides: task config overrides (``envs.make(task, **overrides)``), with a name only.

    Beyond brax's interface: ``task`` (the rpl_jax task), ``episode_length`` (the task's
    horizon: pass it to ``wrap`` / brax's trainers), ``goal_conditioned``,
    ``observation_spec()``, ``unflatten_obs``, ``compute_reward`` / ``is_success`` (the task's,
    broadcasting over leading axes).
    """

    task_name: Optional[str] = None  # set by the registered subclasses

    def __init__(self, task: Union[str, Task, None] = None, *, flatten_obs: bool = True,
                 end_on_divergence: bool = True, **overrides: Any):
        task = self.task_name if task is None else task
        if task is None:
            raise TypeError(f"BraxEnv needs a task: one of {_tasks.names()} or a built task")
        if isinstance(task, str):
            task = _tasks.make(task, **overrides)
        elif overrides:
            raise TypeError(f"task overrides {sorted(overrides)} need a task name, not a built task")
        self.task = task
        self.flatten_obs = bool(flatten_obs)
        self.end_on_divergence = bool(end_on_divergence)
        self.goal_conditioned = bool(task.goal_conditioned)
        self.episode_length = int(task.episode_length)
        self.dt = float(task.dt)
        spec = task.observation_spec()
        if self.goal_conditioned:
            sizes = goal_sizes(spec)
            self._obs_size = sum(sizes.values()) if self.flatten_obs else {k: (n,) for k, n in sizes.items()}
        else:
            shapes = list(spec.values()) if isinstance(spec, dict) else [spec]
            if len(shapes) != 1 or len(shapes[0]) != 1:
                raise ValueError(f"{type(task).__name__}: expected one flat observation, spec {spec}")
            self._obs_size = int(shapes[0][0])

    # ---- brax.envs.Env -------------------------------------------------------------------
    def reset(self, rng: jax.Array) -> brax_base.State:
        s = self.task.reset(rng)
        if not isinstance(s.data, mjx.Data):
            raise TypeError(f"{type(self.task).__name__}: BraxEnv needs tasks whose data is an mjx.Data, "
                            f"got {type(s.data).__name__}")
        metrics = dict(s.metrics)
        if self.end_on_divergence:
            metrics["diverged"] = jnp.zeros((), jnp.float32)
        return brax_base.State(
            pipeline_state=TaskData.of(s.data, s.obs, s.info, jnp.zeros((), jnp.int32)),
            obs=self._obs(s.obs), reward=jnp.asarray(s.reward, jnp.float32),
            done=jnp.asarray(s.done, jnp.float32), metrics=metrics, info={},
        )

    def step(self, state: brax_base.State, action: jax.Array) -> brax_base.State:
        d = state.pipeline_state
        zero = jnp.zeros((), jnp.float32)
        prev = EnvState(data=d.physics, obs=d.task_obs, reward=state.reward, done=state.done,
                        truncated=zero, metrics={}, info=d.task_info)
        s = self.task.step(prev, action)
        obs = self._obs(s.obs)
        reward = jnp.asarray(s.reward, jnp.float32)
        done = jnp.asarray(s.done, jnp.float32)
        task_metrics = dict(s.metrics)
        if self.end_on_divergence:
            ok = step_ok(self.task, s.data, s.obs, reward)
            obs = jax.tree_util.tree_map(lambda x: jnp.where(ok, x, jnp.zeros_like(x)), obs)
            reward = jnp.where(ok, reward, 0.0)
            done = jnp.where(ok, done, 1.0)
            task_metrics = {k: jnp.where(ok, v, jnp.zeros_like(v)) for k, v in task_metrics.items()}
            task_metrics["diverged"] = 1.0 - ok.astype(jnp.float32)
        # Update, not replace: brax's wrappers keep keys of their own here (EvalWrapper's "reward").
        metrics = dict(state.metrics)
        metrics.update(task_metrics)
        return state.replace(
            pipeline_state=TaskData.of(s.data, s.obs, s.info, d.t + 1),
            obs=obs, reward=reward, done=done, metrics=metrics,
        )

    @property
    def observation_size(self):
        return self._obs_size

    @property
    def action_size(self) -> int:
        return int(self.task.action_size)

    @property
    def backend(self) -> str:
        return "mjx"

    # ---- goal helpers --------------------------------------------------------------------
    def observation_spec(self) -> dict:
        return self.task.observation_spec()

    def unflatten_obs(self, flat: Any) -> dict:
        """``State.obs`` (any leading axes) back to the goal dict (:data:`GOAL_KEYS`)."""
        self._need_goals()
        return unflatten_goal_obs(flat, self.task.observation_spec())

    def compute_reward(self, achieved_goal: jax.Array, desired_goal: jax.Array) -> jax.Array:
        self._need_goals()
        return self.task.compute_reward(achieved_goal, desired_goal)

    def is_success(self, achieved_goal: jax.Array, desired_goal: jax.Array) -> jax.Array:
        self._need_goals()
        return self.task.is_success(achieved_goal, desired_goal)

    def _need_goals(self) -> None:
        if not self.goal_conditioned:
            raise ValueError(f"{type(self.task).__name__} is not goal-conditioned")

    def _obs(self, obs: Any) -> Any:
        if self.goal_conditioned and self.flatten_obs:
            return flatten_goal_obs(obs)
        if self.goal_conditioned:
            return {k: obs[k] for k in GOAL_KEYS}
        return obs

    def __repr__(self) -> str:
        return f"{type(self).__name__}({type(self.task).__name__}, episode_length={self.episode_length})"


class FreshAutoResetWrapper(brax_base.Wrapper):
    """Auto-reset for a batched env (under ``VmapWrapper``): an env whose episode is done starts
    a NEW episode drawn from its own key stream (``info["reset_rng"]``), where brax's
    ``AutoResetWrapper`` returns it to its first state. Replaces ``pipeline_state`` and
    ``obs`` (for :class:`BraxEnv`, the whole episode state) where ``done``; the batched reset
    runs only at steps where some env is done."""

    def reset(self, rng: jax.Array) -> brax_base.State:
        state = self.env.reset(rng)
        info = dict(state.info)
        info["reset_rng"] = jax.vmap(lambda k: jax.random.fold_in(k, 0x5EED))(rng)
        return state.replace(info=info)

    def step(self, state: brax_base.State, action: jax.Array) -> brax_base.State:
        info = dict(state.info)
        if "steps" in info:  # EpisodeWrapper's counter restarts with the episode
            info["steps"] = jnp.where(state.done, jnp.zeros_like(info["steps"]), info["steps"])
        state = state.replace(done=jnp.zeros_like(state.done), info=info)
        state = self.env.step(state, action)
        split = jax.vmap(jax.random.split)(state.info["reset_rng"])
        stream, keys = split[:, 0], split[:, 1]
        done = state.done > 0

        def where_done(x, y):
            return jnp.where(jnp.reshape(done, done.shape + (1,) * (x.ndim - done.ndim)), x, y)

        def fresh(_):
            new = self.env.reset(keys)
            return jax.tree_util.tree_map(where_done, (new.pipeline_state, new.obs),
                                          (state.pipeline_state, state.obs))

        def keep(_):
            return state.pipeline_state, state.obs

        pipeline_state, obs = jax.lax.cond(jnp.any(done), fresh, keep, None)
        info = dict(state.info)
        info["reset_rng"] = stream
        return state.replace(pipeline_state=pipeline_state, obs=obs, info=info)


def wrap(env: brax_base.Env, episode_length: Optional[int] = None, action_repeat: int = 1,
         randomization_fn: Optional[Callable] = None) -> brax_base.Wrapper:
    """``brax.envs.training.wrap`` with :class:`FreshAutoResetWrapper` for brax's
    ``AutoResetWrapper``: ``VmapWrapper``, ``EpisodeWrapper(episode_length, action_repeat)``,
    fresh auto-reset. A drop-in ``wrap_env_fn`` for brax's trainers. ``episode_length``
    defaults to the env's ``episode_length`` (brax's own default, 1000, is not a task's).
    ``randomization_fn`` is not supported: the tasks randomise each episode themselves."""
    if randomization_fn is not None:
        raise ValueError("rpl_jax.interop.brax.wrap: randomization_fn is not supported (the tasks "
                         "randomise friction, mass, size... per episode themselves; see their configs)")
    if episode_length is None:
        episode_length = getattr(env, "episode_length", None)
        if episode_length is None:
            raise ValueError("wrap: episode_length is required for an env without an episode_length")
    env = brax_training.VmapWrapper(env)
    env = brax_training.EpisodeWrapper(env, int(episode_length), int(action_repeat))
    return FreshAutoResetWrapper(env)


_CLASSES: Dict[str, type] = {}


def env_class(name: str) -> type:
    """The :class:`BraxEnv` subclass for task ``name`` (what :func:`register` registers):
    ``env_class("FetchPush")(**overrides)``. One class per name, kept as an attribute of this
    module (``rpl_jax.interop.brax.FetchPushBraxEnv``) so that instances pickle."""
    _tasks.check_name(name)
    if name not in _CLASSES:
        cls = type(f"{name}BraxEnv", (BraxEnv,), {"task_name": name, "__module__": __name__,
                                                   "__doc__": f"{name} as a brax Env (rpl_jax.interop.brax.BraxEnv)."})
        if cls.__name__.isidentifier():
            globals()[cls.__name__] = cls
        _CLASSES[name] = cls
    return _CLASSES[name]


def register(names: Optional[list] = None) -> list:
    """Registers tasks (default: every one of ``envs.names()``) with
    ``brax.envs.register_environment`` as ``rpl_jax_<Task>``; returns the registered names.
    Idempotent."""
    out = []
    for name in _tasks.names() if names is None else names:
        brax_envs.register_environment(NAME_PREFIX + name, env_class(name))
        out.append(NAME_PREFIX + name)
    return out


REGISTERED = register()

__all__ = ["BraxEnv", "TaskData", "FreshAutoResetWrapper", "wrap", "register", "env_class", "NAME_PREFIX",
           "REGISTERED", "GOAL_KEYS"]
