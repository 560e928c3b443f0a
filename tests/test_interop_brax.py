"""rpl_jax.interop.brax: every task as a ``brax.envs.Env``.

FetchReach, two envs: under brax's own ``wrap`` (vmap, episode, auto-reset), jitted, the
adapter's trajectory equals the native task's (``jax.vmap`` of its reset and step) over a
whole 50-step episode; brax's auto-reset then returns each env to its first state (the task's
state with it), a non-finite step ends its episode with zeros instead of NaNs, and
:func:`rpl_jax.interop.brax.wrap` starts fresh episodes. Skipped without the brax extra.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("brax", reason="the brax extra is not installed (pip install 'rpl_jax[brax]')")

import brax.envs  # noqa: E402

import envs  # noqa: E402
from rpl_jax.interop import GOAL_KEYS, flatten_goal_obs, unflatten_goal_obs  # noqa: E402
from rpl_jax.interop import brax as rpl_brax  # noqa: E402

N = 2
T = 50  # FetchReach's horizon
STEPS = T + 2  # one episode, the auto-reset step, and one step of the next episode


@pytest.fixture(scope="module")
def env():
    return brax.envs.get_environment("rpl_jax_FetchReach")


@pytest.fixture(scope="module")
def runs(env):
    """The adapter under ``brax.envs.training.wrap`` and the native task, same keys and actions.
    Env 1 gets a NaN action at the last step."""
    task = env.task
    keys = jax.random.split(jax.random.PRNGKey(3), N)
    actions = jax.random.uniform(jax.random.PRNGKey(4), (STEPS, N, task.action_size), jnp.float32, -1.0, 1.0)
    actions = actions.at[STEPS - 1, 1].set(jnp.nan)
    wrapped = brax.envs.training.wrap(env, episode_length=env.episode_length)

    @jax.jit
    def brax_run(keys, actions):
        s0 = wrapped.reset(keys)

        def body(s, a):
            s = wrapped.step(s, a)
            return s, dict(obs=s.obs, reward=s.reward, done=s.done, metrics=s.metrics, qpos=s.pipeline_state.qpos,
                           t=s.pipeline_state.t, goal=s.pipeline_state.task_info["goal"],
                           truncation=s.info["truncation"])

        return s0, jax.lax.scan(body, s0, actions)[1]

    @jax.jit
    def native_run(keys, actions):
        s0 = jax.vmap(task.reset)(keys)

        def body(s, a):
            s = jax.vmap(task.step)(s, a)
            return s, dict(obs=s.obs, reward=s.reward, done=s.done, metrics=s.metrics, qpos=s.data.qpos)

        return s0, jax.lax.scan(body, s0, actions[:T])[1]

    return jax.device_get((brax_run(keys, actions), native_run(keys, actions)))


def test_registered_names_and_sizes(env):
    shipped = [f"rpl_jax_{n}" for n in envs.BUILTIN]  # a test may have added probe tasks
    assert set(shipped) <= set(rpl_brax.REGISTERED)
    assert rpl_brax.register(list(envs.BUILTIN)) == shipped  # idempotent
    assert isinstance(env, rpl_brax.BraxEnv) and isinstance(env, brax.envs.Env)
    assert type(env.task).__name__ == "FetchReach"
    assert (env.observation_size, env.action_size, env.backend, env.episode_length) == (16, 4, "mjx", 50)
    # task overrides through brax's registry
    dense = brax.envs.get_environment("rpl_jax_FetchReach", reward_type="dense")
    assert dense.task.cfg.reward_type == "dense"


def test_flatten_order_and_inverse():
    spec = {"observation": (4,), "achieved_goal": (2,), "desired_goal": (3,)}
    obs = {k: np.arange(n[0], dtype=np.float32) + 10 * i for i, (k, n) in enumerate(spec.items())}
    flat = flatten_goal_obs(obs)
    assert flat.shape == (9,) and isinstance(flat, np.ndarray)
    np.testing.assert_array_equal(flat, np.concatenate([obs[k] for k in GOAL_KEYS]))
    back = unflatten_goal_obs(flat[None], spec)
    assert list(back) == list(GOAL_KEYS)
    for k in spec:
        np.testing.assert_array_equal(back[k][0], obs[k])
    with pytest.raises(ValueError, match="expected 9"):
        unflatten_goal_obs(flat[:-1], spec)


def test_trajectory_equals_native_task(env, runs):
    (b0, b), (n0, n) = runs
    close = dict(rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(b0.obs, flatten_goal_obs(n0.obs), **close)
    for k, v in env.unflatten_obs(b0.obs).items():
        np.testing.assert_allclose(v, n0.obs[k], **close)
    np.testing.assert_allclose(b0.pipeline_state.qpos, n0.data.qpos, **close)
    # Steps 1..T-1 (index < T-1): everything equal. At T the auto-reset replaces obs and physics.
    m = T - 1
    np.testing.assert_allclose(b["obs"][:m], flatten_goal_obs(n["obs"])[:m], **close)
    np.testing.assert_allclose(b["qpos"][:m], n["qpos"][:m], **close)
    np.testing.assert_allclose(b["reward"][:T], n["reward"], **close)
    for k in ("is_success", "distance"):
        np.testing.assert_allclose(b["metrics"][k][:T], n["metrics"][k], **close)
    np.testing.assert_array_equal(b["done"][:m], n["done"][:m])
    np.testing.assert_array_equal(b["metrics"]["diverged"][:T], 0.0)
    np.testing.assert_array_equal(b["t"][:m], np.repeat(np.arange(1, T)[:, None], N, axis=1))
    assert b["reward"].dtype == np.float32 and b["obs"].dtype == np.float32


def test_brax_auto_reset_restores_the_first_state(runs):
    (b0, b), _ = runs
    # The horizon: EpisodeWrapper truncates, AutoResetWrapper returns the first obs and state.
    np.testing.assert_array_equal(b["done"][T - 1], 1.0)
    np.testing.assert_array_equal(b["truncation"][T - 1], 1.0)
    np.testing.assert_array_equal(b["obs"][T - 1], b0.obs)
    np.testing.assert_array_equal(b["qpos"][T - 1], b0.pipeline_state.qpos)
    np.testing.assert_array_equal(b["t"][T - 1], 0)
    np.testing.assert_array_equal(b["goal"][T - 1], b0.pipeline_state.task_info["goal"])
    np.testing.assert_array_equal(b["done"][T], 0.0)
    np.testing.assert_array_equal(b["t"][T], 1)


def test_non_finite_step_ends_the_episode_without_nans(runs):
    (b0, b), _ = runs
    last = STEPS - 1
    assert b["metrics"]["diverged"][last].tolist() == [0.0, 1.0]
    assert b["done"][last].tolist() == [0.0, 1.0]
    assert b["reward"][last, 1] == 0.0
    for leaf in (b["obs"][last], b["qpos"][last], b["reward"][last], *b["metrics"].values()):
        assert np.all(np.isfinite(leaf))
    np.testing.assert_array_equal(b["obs"][last, 1], b0.obs[1])  # restarted by the auto-reset


def test_fresh_wrap_draws_new_episodes(env):
    horizon = 3
    wrapped = rpl_brax.wrap(env, episode_length=horizon)

    @jax.jit
    def run(keys):
        s0 = wrapped.reset(keys)

        def body(s, _):
            s = wrapped.step(s, jnp.zeros((N, env.action_size)))
            return s, (s.obs, s.done, s.pipeline_state.t, s.info["steps"])

        return s0, jax.lax.scan(body, s0, None, length=horizon + 1)[1]

    s0, (obs, done, t, steps) = jax.device_get(run(jax.random.split(jax.random.PRNGKey(5), N)))
    assert done[:, 0].tolist() == [0.0, 0.0, 1.0, 0.0]
    assert t[:, 0].tolist() == [1, 2, 0, 1] and steps[:, 0].tolist() == [1, 2, 3, 1]
    goals = env.unflatten_obs(obs)["desired_goal"]
    first = env.unflatten_obs(s0.obs)["desired_goal"]
    np.testing.assert_array_equal(goals[1], first)  # the first episode keeps its goal
    assert np.all(np.abs(goals[2] - first).max(axis=-1) > 1e-4)  # a new episode: new goals
    with pytest.raises(ValueError, match="randomization_fn"):
        rpl_brax.wrap(env, randomization_fn=lambda sys: (sys, None))


def test_dict_observations_keep_the_goal_keys():
    env = rpl_brax.BraxEnv("FetchReach", flatten_obs=False)
    assert env.observation_size == {"achieved_goal": (3,), "desired_goal": (3,), "observation": (10,)}
    s = jax.jit(env.reset)(jax.random.PRNGKey(0))
    assert list(s.obs) == list(GOAL_KEYS) and s.obs["observation"].shape == (10,)
    with pytest.raises(TypeError, match="need a task name"):
        rpl_brax.BraxEnv(env.task, reward_type="dense")
