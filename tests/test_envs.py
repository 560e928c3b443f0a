"""The env contract on every registered task: jit, shapes, rewards, determinism, auto-reset
(goal-conditioned tasks: HER's recomputed rewards and goals too)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from mujoco import mjx

import envs
from envs.env import VecEnv, flatten_obs
from envs.mjcf import MjxTask

N = 4
HORIZON = 20  # short episodes so 100 steps cross several auto-resets
STEPS = 100


class Rollout:
    """One compiled 100-step random-action rollout per task, shared by the tests below."""

    def __init__(self, name):
        self.env = envs.make(name)
        self.venv = VecEnv(self.env, N, episode_length=HORIZON)

        def run(key):
            k0, k1 = jax.random.split(key)
            s0 = self.venv.reset(k0)

            def body(s, k):
                a = jax.random.uniform(k, (N, self.env.action_size), minval=-1, maxval=1)
                s2 = self.venv.step(s, a)
                out = dict(obs=s2.obs, final_obs=s2.info["final_obs"], reward=s2.reward,
                           done=s2.done, truncated=s2.truncated, t=s2.info["t"],
                           end=s2.info["episode_end"], rng_before=s.info["rng"],
                           success=s2.metrics["is_success"],
                           goal_free=s2.metrics.get("goal_free_reward", jnp.zeros_like(s2.reward)),
                           qpos=s2.data.qpos, qvel=s2.data.qvel)
                return s2, out

            _, traj = jax.lax.scan(body, s0, jax.random.split(k1, STEPS))
            # What env.reset gives for the keys the first auto-reset must use (split(rng)[1]):
            # in the same program, which compiles faster than a second one (FetchPush on 2 CPU cores:
            # 22 s against 19 + 9 s).
            reset_keys = jax.vmap(lambda r: jax.random.split(r)[1])(traj["rng_before"][HORIZON - 1])
            return s0, traj, jax.vmap(self.env.reset)(reset_keys).obs

        self.run = jax.jit(run)
        self.s0, self.traj, self.fresh_obs = jax.device_get(self.run(jax.random.PRNGKey(0)))


_CACHE = {}


@pytest.fixture(scope="session", params=envs.names())
def rollout(request):
    if request.param not in _CACHE:
        _CACHE[request.param] = Rollout(request.param)
    return _CACHE[request.param]


def goal_task(rollout):
    """Skips a test of goal-conditioned behaviour on a task without goals."""
    if not rollout.env.goal_conditioned:
        pytest.skip(f"{type(rollout.env).__name__} is not goal-conditioned")


def test_observation_shapes_match_spec(rollout):
    spec = rollout.env.observation_spec()
    if not rollout.env.goal_conditioned:  # one flat observation
        assert set(spec) == {"observation"}
        assert rollout.s0.obs.shape == (N,) + spec["observation"]
        assert rollout.traj["obs"].shape == (STEPS, N) + spec["observation"]
        assert rollout.traj["obs"].dtype == np.float32
        return
    assert set(rollout.s0.obs) == set(spec) == {"observation", "achieved_goal", "desired_goal"}
    for key, shape in spec.items():
        assert rollout.s0.obs[key].shape == (N,) + shape
        assert rollout.traj["obs"][key].shape == (STEPS, N) + shape
        assert rollout.traj["obs"][key].dtype == np.float32


def test_no_nan_over_random_steps(rollout):
    for leaf in jax.tree_util.tree_leaves(rollout.traj):
        if np.issubdtype(np.asarray(leaf).dtype, np.floating):
            assert np.all(np.isfinite(leaf))


def test_stored_reward_equals_compute_reward(rollout):
    goal_task(rollout)
    fo = rollout.traj["final_obs"]
    recomputed = rollout.env.compute_reward(fo["achieved_goal"], fo["desired_goal"])
    goal_free = rollout.traj["goal_free"]
    if np.all(goal_free == 0):
        np.testing.assert_array_equal(recomputed, rollout.traj["reward"])
    else:  # goal-free terms (env contract): reward = compute_reward + goal_free_reward
        np.testing.assert_allclose(recomputed + goal_free, rollout.traj["reward"], rtol=1e-6, atol=1e-6)
    success = rollout.env.is_success(fo["achieved_goal"], fo["desired_goal"])
    np.testing.assert_array_equal(success, rollout.traj["success"])


def test_batched_compute_reward_shape(rollout):
    goal_task(rollout)
    ag = rollout.traj["obs"]["achieved_goal"][0]
    dg = rollout.traj["obs"]["desired_goal"][0]
    assert rollout.env.compute_reward(ag, dg).shape == (N,)
    assert rollout.env.compute_reward(ag[None], dg[None]).shape == (1, N)
    dense = envs.make(type(rollout.env).__name__, reward_type="dense")
    np.testing.assert_allclose(dense.compute_reward(ag, dg), -np.linalg.norm(ag - dg, axis=-1), rtol=1e-6)


def test_same_key_gives_identical_rollout(rollout):
    _, again, _ = jax.device_get(rollout.run(jax.random.PRNGKey(0)))
    for a, b in zip(jax.tree_util.tree_leaves(rollout.traj), jax.tree_util.tree_leaves(again)):
        np.testing.assert_array_equal(a, b)
    _, other, _ = jax.device_get(rollout.run(jax.random.PRNGKey(1)))
    drawn = (lambda o: o["desired_goal"]) if rollout.env.goal_conditioned else (lambda o: o)
    assert not np.array_equal(drawn(other["obs"]), drawn(rollout.traj["obs"]))


def test_time_limit_truncates_and_counts(rollout):
    traj = rollout.traj
    ends = traj["end"]
    # No early termination in Fetch tasks: every episode ends by truncation at HORIZON.
    assert np.all(traj["done"] == 0)
    np.testing.assert_array_equal(ends, traj["truncated"])
    expected = np.zeros((STEPS, N))
    expected[HORIZON - 1 :: HORIZON] = 1
    np.testing.assert_array_equal(ends, expected)
    np.testing.assert_array_equal(traj["t"], np.where(ends > 0, 0, (np.arange(STEPS)[:, None] % HORIZON) + 1))


def test_auto_reset_keeps_final_obs_and_starts_new_episode(rollout):
    traj = rollout.traj
    k = HORIZON - 1  # first boundary
    # Off the boundary the next obs is the acted-on obs.
    jax.tree_util.tree_map(lambda o, f: np.testing.assert_array_equal(o[k - 1], f[k - 1]), traj["obs"], traj["final_obs"])
    # On it, obs is a fresh reset: rollout.fresh_obs is env.reset of split(rng)[1] for the rng
    # each env held before step k. A reset fused differently by XLA may differ in the last
    # bits (e.g. an IK solve): 1e-6.
    jax.tree_util.tree_map(lambda o, f: np.testing.assert_allclose(o[k], f, rtol=1e-6, atol=1e-6), traj["obs"],
                           rollout.fresh_obs)
    if not rollout.env.goal_conditioned:
        return
    # final_obs continues the old episode (same goal).
    np.testing.assert_array_equal(traj["final_obs"]["desired_goal"][k], traj["obs"]["desired_goal"][k - 1])
    assert not np.allclose(traj["obs"]["desired_goal"][k], traj["final_obs"]["desired_goal"][k])
    # The step after the boundary continues the new episode.
    np.testing.assert_array_equal(traj["final_obs"]["desired_goal"][k + 1], traj["obs"]["desired_goal"][k])


def test_flatten_obs_is_observation_then_goal(rollout):
    flat = flatten_obs(rollout.s0.obs)
    spec = rollout.env.observation_spec()
    assert flat.shape == (N, spec["observation"][0] + spec.get("desired_goal", (0,))[0])


# Per task: make() arguments, and what its observation reads from the data given the reset's state.
# The resets skip mjx.forward (Fetch and screw run mjx.kinematics, the pusher nothing): a term that
# needs more (a sensor, a contact force, a bias force off rest) would be stale in the reset's
# observation. PickAndPlace has every Fetch term (object, free fingers); the screw's axis is tilted.
def test_every_task_is_an_mjx_task_with_its_episode_params_in_one_place(rollout):
    """An episode's drawn model fields live in ``info["params"]`` on every task, so one call,
    ``model_for(info["params"])``, gives the model an episode steps."""
    env = rollout.env.unwrapped
    assert isinstance(env, MjxTask)
    assert "params" in rollout.s0.info
    assert env.dt == pytest.approx(env.cfg.n_substeps * env.cfg.timestep)
    assert env.mj_model.opt.iterations == env.cfg.solver_iterations


READ_OBS = {
    "FetchPickAndPlace": ({}, lambda env, s, d: env._obs(d, s.info["goal"])),
    "ScrewCap": ({"axis": (1.0, 0.0, 1.0), "axis_tilt_range": (0.2, 0.6)},
                 lambda env, s, d: (env._obs(d, dict(s.info, contact0=d.site_xpos[env._site])), d.site_xpos[env._site])),
    "PusherPolicy1": ({}, lambda env, s, d: env._obs(d, s.info["goal"], s.info["step"], jnp.zeros(2, jnp.float32))),
    "NutAssembly": ({}, lambda env, s, d: env._obs(d, s.info["goal"])),
    "PegInHole": ({}, lambda env, s, d: env._obs(d)),
}
@pytest.mark.parametrize("name", sorted(READ_OBS))
def test_reset_observation_equals_one_read_after_a_full_forward(name):
    kwargs, read = READ_OBS[name]
    env = envs.make(name, **kwargs)

    def both(key):
        s = env.reset(key)
        model = env.model_for(s.info["params"])
        return read(env, s, s.data), read(env, s, mjx.forward(model, s.data))

    reset, full = jax.device_get(jax.jit(jax.vmap(both))(jax.random.split(jax.random.PRNGKey(2), 8)))
    for a, b in zip(jax.tree_util.tree_leaves(reset), jax.tree_util.tree_leaves(full)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-6)


def test_rewards_lie_within_the_declared_bounds(rollout):
    # The learner clips its TD targets to the value range these bounds imply
    # (rpl_jax.train.value_range): a bound narrower than the task's rewards would bias the critic.
    low, high = rollout.env.reward_bounds
    assert low <= high
    reward = np.asarray(rollout.traj["reward"])
    assert np.all(reward >= low) and np.all(reward <= high), (reward.min(), reward.max(), (low, high))
    if rollout.env.goal_conditioned:  # HER's relabelled rewards too: every achieved goal against every goal
        ag = rollout.traj["final_obs"]["achieved_goal"].reshape(-1, rollout.traj["final_obs"]["achieved_goal"].shape[-1])
        dg = rollout.traj["final_obs"]["desired_goal"].reshape(ag.shape)
        for variant in ({}, {"reward_type": "dense"}):
            try:
                env = envs.make(type(rollout.env).__name__, **variant)
            except (TypeError, ValueError):
                continue  # no dense variant
            r = np.asarray(env.compute_reward(ag[:, None], dg[None, :]))
            lo, hi = env.reward_bounds
            assert np.all(r >= lo) and np.all(r <= hi), (variant, r.min(), r.max(), (lo, hi))
