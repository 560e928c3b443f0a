"""Cheap pure-jnp tasks implementing the Env contract, with analytic values.

Each ``q(obs, action, gamma)`` gives the true Q of the (fixed) task; learners must reach it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from envs.env import Env, EnvState


def _state(data, obs, reward=0.0, done=0.0, metrics=None) -> EnvState:
    return EnvState(
        data=data,
        obs=obs,
        reward=jnp.asarray(reward, jnp.float32),
        done=jnp.asarray(done, jnp.float32),
        truncated=jnp.zeros((), jnp.float32),
        metrics={} if metrics is None else metrics,
        info={},
    )


class ConstantReward(Env):
    """One step, reward 1, terminates: Q = 1."""

    action_size = 1
    episode_length = 1
    goal_conditioned = False

    def reset(self, key):
        return _state((), jnp.zeros((1,), jnp.float32))

    def step(self, state, action):
        return _state((), state.obs, 1.0, 1.0)

    @staticmethod
    def q(obs, action, gamma):
        return jnp.ones(obs.shape[:1])


class ObsReward(Env):
    """One step, reward = obs in {-1, 1}, terminates: Q(s) = s."""

    action_size = 1
    episode_length = 1
    goal_conditioned = False

    def reset(self, key):
        return _state((), jnp.where(jax.random.bernoulli(key), 1.0, -1.0)[None].astype(jnp.float32))

    def step(self, state, action):
        return _state((), state.obs, state.obs[0], 1.0)

    @staticmethod
    def q(obs, action, gamma):
        return obs[:, 0]


class TwoStep(Env):
    """obs = [t]; reward 1 per step; terminates after 2 steps: Q(0) = 1 + gamma, Q(1) = 1."""

    action_size = 1
    episode_length = 2
    goal_conditioned = False

    def reset(self, key):
        return _state((), jnp.zeros((1,), jnp.float32))

    def step(self, state, action):
        return _state((), state.obs + 1.0, 1.0, state.obs[0])

    @staticmethod
    def q(obs, action, gamma):
        return jnp.where(obs[:, 0] > 0.5, 1.0, 1.0 + gamma)


class ActionReward(Env):
    """One step, obs s ~ U(-0.5, 0.5), reward -(a - s)^2, terminates: Q(s, a) = -(a - s)^2."""

    action_size = 1
    episode_length = 1
    goal_conditioned = False

    def reset(self, key):
        return _state((), jax.random.uniform(key, (1,), minval=-0.5, maxval=0.5))

    def step(self, state, action):
        return _state((), state.obs, -jnp.square(action[0] - state.obs[0]), 1.0)

    @staticmethod
    def q(obs, action, gamma):
        return -jnp.square(action[:, 0] - obs[:, 0])


class Truncated(Env):
    """Reward 1 forever, cut at T = 3 by the time limit: bootstrapping gives Q = 1/(1-gamma)."""

    action_size = 1
    episode_length = 3
    goal_conditioned = False

    def reset(self, key):
        return _state((), jnp.zeros((1,), jnp.float32))

    def step(self, state, action):
        return _state((), state.obs, 1.0, 0.0)

    @staticmethod
    def q(obs, action, gamma):
        return jnp.full(obs.shape[:1], 1.0 / (1.0 - gamma))


class PointGoal(Env):
    """Goal-conditioned 2-D point: position += 0.2 * action; goal ~ U(-0.6, 0.6)^2 (reachable); T = 10.

    Dense reward ``-d`` (or sparse ``-(d > threshold)``), success ``d < threshold`` (0.1).
    """

    action_size = 2
    goal_conditioned = True

    def __init__(self, reward_type: str = "dense", episode_length: int = 10, threshold: float = 0.1):
        self.reward_type = reward_type
        self.episode_length = episode_length
        self.threshold = threshold

    def _obs(self, pos, goal):
        return {"observation": pos, "achieved_goal": pos, "desired_goal": goal}

    def compute_reward(self, achieved_goal, desired_goal):
        d = jnp.linalg.norm(achieved_goal - desired_goal, axis=-1)
        return -d if self.reward_type == "dense" else -(d > self.threshold).astype(jnp.float32)

    def is_success(self, achieved_goal, desired_goal):
        return (jnp.linalg.norm(achieved_goal - desired_goal, axis=-1) < self.threshold).astype(jnp.float32)

    def reset(self, key):
        k_p, k_g = jax.random.split(key)
        pos = jax.random.uniform(k_p, (2,), minval=-0.5, maxval=0.5)
        goal = jax.random.uniform(k_g, (2,), minval=-0.6, maxval=0.6)
        return _state(goal, self._obs(pos, goal), metrics={"is_success": self.is_success(pos, goal)})

    def step(self, state, action):
        goal = state.data
        pos = jnp.clip(state.obs["observation"] + 0.2 * action, -1.5, 1.5)
        return _state(
            goal,
            self._obs(pos, goal),
            self.compute_reward(pos, goal),
            0.0,
            metrics={"is_success": self.is_success(pos, goal)},
        )


class DivergingPoint(PointGoal):
    """PointGoal whose physics diverges in the envs of batch index ``nan_envs``: their
    position (in ``data`` and the observation) becomes ``value`` (NaN, or a huge finite
    number) at step ``nan_step`` of every episode (the env index is
    ``jax.lax.axis_index(ENV_AXIS)`` under VecEnv)."""

    def __init__(self, nan_envs=(), nan_step: int = 3, value: float = float("nan"), **kwargs):
        super().__init__(**kwargs)
        self.nan_envs, self.nan_step, self.value = tuple(nan_envs), nan_step, float(value)

    def reset(self, key):
        s = super().reset(key)
        return s.replace(data={"goal": s.data, "pos": s.obs["observation"], "t": jnp.zeros((), jnp.int32)})

    def step(self, state, action):
        from envs.env import ENV_AXIS

        t = state.data["t"] + 1
        s = super().step(state.replace(data=state.data["goal"]), action)
        index = jax.lax.axis_index(ENV_AXIS)
        bad = (t == self.nan_step) & jnp.any(jnp.asarray([index == e for e in self.nan_envs] or [False]))
        pos = jnp.where(bad, self.value, s.obs["observation"])
        goal = state.data["goal"]
        return s.replace(
            data={"goal": goal, "pos": pos, "t": t},
            obs=self._obs(pos, goal),
            reward=self.compute_reward(pos, goal),
            metrics={"is_success": self.is_success(pos, goal)},
        )
