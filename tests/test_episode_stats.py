"""Episode statistics count each env's first episode only: the standalone evaluation
(``rpl_jax.rollout.make_episode_fn``, behind ``rpl-jax rollout`` and ``rpl-jax eval``) and the
training loop's (``rpl_jax.rollout.rollout``) agree on early terminations, auto-reset tails and
divergences. Pure-jnp task, no MJX: compiles in a second."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.env import ENV_AXIS, Env, EnvState, VecEnv
from rpl_jax.rollout import eval_values, evaluate_episodes, make_episode_fn, rollout

T = 5
END = (3, 0, 0, 1)     # control step at which env i terminates (0: never)
DIVERGE = (0, 0, 4, 0)  # control step at which env i's reward is NaN (0: never)
# Per env, of its first episode: is_success at its last step, the sum of its rewards, and
# "distance" at its last finite step. Env 2 succeeded at step 3 and diverged at step 4: a failure.
EXPECTED = {
    "success": [1.0, 1.0, 0.0, 0.0],
    "return": [-2.0, -2.0, -2.0, -1.0],
    "final_distance": [7.0, 5.0, 7.0, 9.0],
}


class Scripted(Env):
    """Counts control steps ``c``; success from step 3 on, reward ``success - 1``."""

    action_size = 1
    episode_length = T
    goal_conditioned = False

    def reset(self, key):
        z = jnp.zeros((), jnp.float32)
        return EnvState(data={"c": z}, obs=jnp.zeros((1,), jnp.float32), reward=z, done=z, truncated=z,
                        metrics={"is_success": z, "distance": z}, info={})

    def step(self, state, action):
        i = jax.lax.axis_index(ENV_AXIS)
        c = state.data["c"] + 1.0
        success = (c >= 3).astype(jnp.float32)
        done = (c == jnp.asarray(END, jnp.float32)[i]).astype(jnp.float32)
        reward = jnp.where(c == jnp.asarray(DIVERGE, jnp.float32)[i], jnp.nan, success - 1.0)
        return state.replace(data={"c": c}, obs=c[None], reward=reward, done=done,
                             metrics={"is_success": success, "distance": 10.0 - c})


@pytest.fixture(scope="module")
def venv():
    return VecEnv(Scripted(), len(END))


def zero_policy(obs, pstate, key):
    return jnp.zeros((1,), jnp.float32), pstate


def test_standalone_evaluation_counts_each_envs_first_episode(venv):
    stats = jax.device_get(make_episode_fn(venv, zero_policy, ())(jax.random.key(0)))
    assert set(stats) == set(EXPECTED)
    for name, want in EXPECTED.items():
        np.testing.assert_array_equal(stats[name], want, err_msg=name)


def test_training_loop_evaluation_agrees(venv):
    policy = lambda obs, cstate, key: (jnp.zeros((len(END), 1)), jnp.zeros((len(END), 1)), cstate)
    values = jax.device_get(eval_values(rollout(venv, policy, None, jax.random.key(0), False)))
    assert set(values) == set(EXPECTED)
    for name, want in EXPECTED.items():
        np.testing.assert_array_equal(values[name], want, err_msg=name)


def test_summary_averages_the_first_episodes(venv):
    summary = evaluate_episodes(venv, zero_policy, (), 8, jax.random.key(1))
    assert summary["success_rate"] == pytest.approx(0.5)
    assert summary["return"] == pytest.approx(-1.75)
    assert summary["final_distance"] == pytest.approx(7.0)


def test_trace_keeps_every_step(venv):
    trace = jax.device_get(make_episode_fn(venv, zero_policy, (), trace=True)(jax.random.key(0)))
    # Env 0 ends at step 3, so steps 4 and 5 are its auto-reset episode's first two.
    np.testing.assert_array_equal(trace["distance"][:, 0], [9.0, 8.0, 7.0, 9.0, 8.0])
