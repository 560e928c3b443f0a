"""rpl_jax.interop.gymnasium: the Gymnasium vector env over the jitted batch, the single env.

FetchReach only (one vector env of 3, one single env, module-scoped so each compiles once):
``check_env`` on the single env; the vector env's spaces, shapes and dtypes, reproducible
seeding, truncation at the horizon and same-step auto-reset (the final observation in
``info``), masked resets, divergence, and the goal-env ``compute_reward`` HER buffers call.
Skipped without the gymnasium extra.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="the gymnasium extra is not installed (pip install 'rpl_jax[gymnasium]')")

from gymnasium.utils.env_checker import check_env  # noqa: E402
from gymnasium.vector import AutoresetMode  # noqa: E402

import envs  # noqa: E402
from rpl_jax.interop import GOAL_KEYS, flatten_goal_obs  # noqa: E402
from rpl_jax.interop import gymnasium as rpl_gym  # noqa: E402

N = 3
T = 50  # FetchReach's horizon
SIZES = {"achieved_goal": 3, "desired_goal": 3, "observation": 10}


@pytest.fixture(scope="module")
def venv():
    v = gymnasium.make_vec("rpl_jax/FetchReach-v0", num_envs=N)
    yield v
    v.close()


@pytest.fixture(scope="module")
def single():
    return rpl_gym.GymEnv("FetchReach")


def run_episode(venv, seed, steps):
    """Resets with ``seed`` and steps ``steps`` times with seeded random actions."""
    obs, _ = venv.reset(seed=seed)
    acts = np.random.default_rng(seed).uniform(-1, 1, (steps, N, 4)).astype(np.float32)
    out = [venv.step(a) for a in acts]
    return obs, out


def test_registered_ids():
    ids = [f"rpl_jax/{n}-v0" for n in envs.BUILTIN]  # the shipped tasks (a test may have added probes)
    assert set(ids) <= set(rpl_gym.REGISTERED) and rpl_gym.register(list(envs.BUILTIN)) == ids
    for i in ids:
        spec = gymnasium.spec(i)
        assert spec.vector_entry_point and spec.max_episode_steps is None


# Unbounded observation boxes, as gymnasium-robotics' Fetch envs have: check_env warns about them.
@pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value is:UserWarning")
def test_single_env_passes_check_env(single):
    check_env(single, skip_render_check=True)


def test_single_env_truncates_at_the_horizon(single):
    obs, info = single.reset(seed=0)
    assert single.observation_space.contains(obs) and set(info) == {"is_success", "distance"}
    flags = []
    for _ in range(T):
        obs, reward, terminated, truncated, info = single.step(single.action_space.sample())
        flags.append((terminated, truncated))
        assert isinstance(reward, float) and single.observation_space.contains(obs)
    assert flags[:-1] == [(False, False)] * (T - 1) and flags[-1] == (False, True)
    assert info["diverged"] is False
    r = single.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
    assert r.shape == () and float(r) == reward


def test_vector_env_spaces_shapes_dtypes(venv):
    assert isinstance(venv, rpl_gym.GymVectorEnv) and isinstance(venv, gymnasium.vector.VectorEnv)
    assert venv.num_envs == N and venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    sos = venv.single_observation_space
    assert isinstance(sos, gymnasium.spaces.Dict) and list(sos.spaces) == list(GOAL_KEYS)
    for k, n in SIZES.items():
        assert sos[k].shape == (n,) and sos[k].dtype == np.float32
        assert venv.observation_space[k].shape == (N, n)
    assert venv.single_action_space == gymnasium.spaces.Box(-1.0, 1.0, (4,), np.float32)
    assert venv.action_space.shape == (N, 4)
    obs, info = venv.reset(seed=0)
    assert venv.observation_space.contains(obs)
    assert set(info) == {"is_success", "_is_success", "distance", "_distance"}
    obs, reward, terminated, truncated, info = venv.step(venv.action_space.sample())
    assert venv.observation_space.contains(obs)
    assert obs["observation"].flags.writeable and reward.flags.writeable  # like gymnasium's own envs
    assert reward.shape == (N,) and reward.dtype == np.float32
    assert terminated.dtype == np.bool_ and truncated.dtype == np.bool_ and terminated.shape == (N,)
    assert info["is_success"].shape == (N,) and info["_is_success"].all() and "final_obs" not in info
    # gymnasium's own flatten of this space is the flat order brax users get
    one = {k: v[0] for k, v in obs.items()}
    np.testing.assert_array_equal(gymnasium.spaces.flatten(sos, one), flatten_goal_obs(one))
    with pytest.raises(ValueError, match="expected"):
        venv.step(np.zeros((N, 3), np.float32))


def test_reset_seeding_is_reproducible(venv):
    a, _ = venv.reset(seed=11)
    b, _ = venv.reset(seed=11)
    c, _ = venv.reset(seed=12)
    d, _ = venv.reset()  # continues the stream of seed 12
    for k in GOAL_KEYS:
        np.testing.assert_array_equal(a[k], b[k])
    assert not np.array_equal(a["desired_goal"], c["desired_goal"])
    assert not np.array_equal(c["desired_goal"], d["desired_goal"])
    assert not np.array_equal(a["desired_goal"][0], a["desired_goal"][1])  # envs differ
    with pytest.raises(TypeError, match="one int"):
        venv.reset(seed=[1, 2, 3])


def test_truncation_and_same_step_autoreset(venv):
    obs0, out = run_episode(venv, seed=5, steps=T + 1)
    for i, (obs, reward, terminated, truncated, info) in enumerate(out):
        assert not terminated.any()
        if i == T - 1:  # the horizon: every env truncated, reset in the same step
            assert truncated.all() and info["_final_obs"].all() and info["_final_info"].all()
            assert info["final_info"]["is_success"].shape == (N,)
            final = info["final_obs"]
            assert final.dtype == object and final.shape == (N,)
            prev_obs = out[i - 1][0]
            for e in range(N):
                assert set(final[e]) == set(GOAL_KEYS)
                # the finished episode's goal; the returned obs starts a new episode
                np.testing.assert_array_equal(final[e]["desired_goal"], prev_obs["desired_goal"][e])
                assert not np.array_equal(obs["desired_goal"][e], final[e]["desired_goal"])
        else:
            assert not truncated.any() and "final_obs" not in info
    # the same seed and actions: the same episodes, across the auto-reset too
    obs0_again, again = run_episode(venv, seed=5, steps=T + 1)
    np.testing.assert_array_equal(obs0["observation"], obs0_again["observation"])
    for (o1, r1, *_), (o2, r2, *_) in zip(out, again):
        np.testing.assert_array_equal(o1["observation"], o2["observation"])
        np.testing.assert_array_equal(r1, r2)


def test_reset_mask_resets_only_the_masked_envs(venv):
    obs, _ = venv.reset(seed=21)
    for _ in range(3):
        moved, *_ = venv.step(np.ones((N, 4), np.float32))
    mask = np.array([True, False, False])
    reset, _ = venv.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(reset["observation"][1:], moved["observation"][1:])
    assert not np.array_equal(reset["observation"][0], moved["observation"][0])
    assert not np.array_equal(reset["desired_goal"][0], obs["desired_goal"][0])  # a new draw
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.ones(N, np.int32)})


def test_divergence_is_truncated_and_flagged(venv):
    venv.reset(seed=2)
    a = np.zeros((N, 4), np.float32)
    a[1] = np.nan
    obs, reward, terminated, truncated, info = venv.step(a)
    assert truncated.tolist() == [False, True, False] and not terminated.any()
    assert info["diverged"].tolist() == [False, True, False] and info["_final_obs"].tolist() == [False, True, False]
    assert np.all(np.isfinite(obs["observation"]))  # env 1 restarted


def test_compute_reward_is_vectorised_like_the_task(venv):
    task = venv.task
    rng = np.random.default_rng(0)
    ag = rng.uniform(1.0, 1.5, (64, 3)).astype(np.float32)
    dg = ag + rng.normal(0, 0.05, (64, 3)).astype(np.float32)
    r = venv.compute_reward(ag, dg, {})
    assert r.shape == (64,) and r.dtype == np.float32
    np.testing.assert_array_equal(r, np.asarray(jax.jit(task.compute_reward)(jnp.asarray(ag), jnp.asarray(dg))))
    assert set(np.unique(r)) <= {-1.0, 0.0} and 0 < (r == 0).sum() < 64
    np.testing.assert_array_equal(venv.compute_reward(ag[:8].reshape(2, 4, 3), dg[:8].reshape(2, 4, 3), None),
                                  r[:8].reshape(2, 4))
    np.testing.assert_array_equal(venv.is_success(ag, dg), r + 1.0)


def test_compute_reward_adds_goal_free_terms():
    v = rpl_gym.GymVectorEnv("ScrewCap", num_envs=2)  # a torque penalty beside the goal reward
    assert v.task.goal_free_reward
    ag, dg = np.zeros((4, 1), np.float32), np.ones((4, 1), np.float32)
    base = np.asarray(v.task.compute_reward(jnp.asarray(ag), jnp.asarray(dg)))
    extra = np.array([-0.1, -0.2, -0.3, -0.4], np.float32)
    np.testing.assert_allclose(v.compute_reward(ag, dg, {"goal_free_reward": extra}), base + extra)
    sb3_infos = np.array([{"goal_free_reward": x} for x in extra], dtype=object)  # SB3's HER form
    np.testing.assert_allclose(v.compute_reward(ag, dg, sb3_infos), base + extra)
    with pytest.raises(ValueError, match="goal_free_reward"):
        v.compute_reward(ag, dg, {})
