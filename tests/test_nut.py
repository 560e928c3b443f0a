"""NutAssembly (envs/nut): reset ranges, the observation and goal layout, the reward types and
the success box, the B.3 state machine's phases on a fixed episode, MJX against C MuJoCo for a
nut dropped over the peg, and the options' errors."""

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from envs.mjx_quiet import mjx

import envs
from envs.env import VecEnv
from envs.nut import controllers
from envs.nut.options import NUT_HALF_HEIGHT, PEG_XY, TABLE_Z

SEATED_Z = TABLE_Z + NUT_HALF_HEIGHT


@pytest.fixture(scope="module")
def env():
    return envs.make("NutAssembly")


def test_registered_with_its_controller_and_light_options():
    assert "NutAssembly" in envs.names() and "NutAssembly" in envs.BUILTIN
    assert envs.controller_names("NutAssembly") == ["state_machine"]
    envs.check_options("NutAssembly", {"reward_type": "staged", "nut_yaw_range": (0.0, 1.0)})


def test_reset_positions_in_range_and_observation_layout(env):
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(3), 64))
    obs = jax.device_get(states.obs)
    assert env.observation_spec() == {"observation": (16,), "achieved_goal": (3,), "desired_goal": (3,)}
    assert obs["observation"].shape == (64, 16) and obs["achieved_goal"].shape == (64, 3)
    o, c = obs["observation"], env.cfg
    # The report's 20: gripper pose (7) + nut pose (7) + the two goals (6); then the fingers.
    assert o[:, :14].shape[1] + obs["achieved_goal"].shape[1] + obs["desired_goal"].shape[1] == 20
    np.testing.assert_allclose(o[:, 0:3], np.tile(c.initial_gripper, (64, 1)), atol=1e-6)
    np.testing.assert_allclose(o[:, 3:7], np.tile([1.0, 0, 0, 0], (64, 1)), atol=1e-6)
    nut = o[:, 7:10]
    assert np.all((nut[:, 0] >= c.nut_x_range[0]) & (nut[:, 0] <= c.nut_x_range[1]))
    assert np.all((nut[:, 1] >= c.nut_y_range[0]) & (nut[:, 1] <= c.nut_y_range[1]))
    np.testing.assert_allclose(nut[:, 2], SEATED_Z, atol=1e-6)
    np.testing.assert_array_equal(obs["achieved_goal"], nut)
    goal = obs["desired_goal"]  # the peg's axis at a seated nut's height
    assert np.all((goal[:, 0] >= c.peg_x_range[0]) & (goal[:, 0] <= c.peg_x_range[1]))
    assert np.all((goal[:, 1] >= c.peg_y_range[0]) & (goal[:, 1] <= c.peg_y_range[1]))
    np.testing.assert_allclose(goal[:, 2], SEATED_Z, atol=1e-6)
    peg = jax.vmap(lambda s: env.model_for(s.info["params"]).body_pos[env._peg])(states)
    np.testing.assert_allclose(np.asarray(peg)[:, :2], goal[:, :2], atol=1e-7)
    quat = o[:, 10:14]
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(quat[:, 1:3], 0.0, atol=1e-7)  # upright: a rotation about z only
    yaw = np.mod(2 * np.arctan2(quat[:, 3], quat[:, 0]), 2 * math.pi)
    assert yaw.min() < 1.0 and yaw.max() > 5.0  # spread over the full turn
    np.testing.assert_allclose(o[:, 14:16], 0.045)  # fingers open


def test_success_box_and_reward_types():
    sparse, dense, staged = (envs.make("NutAssembly", reward_type=r) for r in ("sparse", "dense", "staged"))
    goal = np.array([*PEG_XY, SEATED_Z], np.float32)
    ag = goal + np.array([
        [0.0, 0.0, 0.0],        # seated on the peg
        [0.029, -0.029, 0.0],   # inside the 3 cm box in x and y
        [0.031, 0.0, 0.0],      # outside in x
        [0.0, 0.0, 0.036],      # 5.1 cm above the table: lodged on the peg's top
        [0.0, 0.0, 0.034],
    ], np.float32)
    expected = np.array([1, 1, 0, 0, 1], np.float32)
    np.testing.assert_array_equal(sparse.is_success(ag, goal), expected)
    np.testing.assert_array_equal(sparse.compute_reward(ag, goal), expected - 1)
    np.testing.assert_allclose(dense.compute_reward(ag, goal), -np.linalg.norm(ag - goal, axis=1), rtol=1e-6)
    assert sparse.relabelable and dense.relabelable and not staged.relabelable
    assert sparse.compute_reward(ag[None], goal).shape == (1, 5)


def test_staged_reward_terms_follow_robosuite():
    env = envs.make("NutAssembly", reward_type="staged")
    obs = {"observation": jnp.zeros(16).at[0:3].set(jnp.array([0.0, 0.0, TABLE_Z + 0.1])),
           "achieved_goal": jnp.array([0.0, 0.0, TABLE_Z + 0.1]), "desired_goal": jnp.array([*PEG_XY, SEATED_Z])}
    free = env._metrics(obs, None, grasped=jnp.float32(0.0))
    held = env._metrics(obs, None, grasped=jnp.float32(1.0))
    assert float(free["reward_staged"]) == pytest.approx(0.1)  # reaching only: gripper on the nut
    assert float(free["reward_grasp"]) == float(free["reward_lift"]) == float(free["reward_hover"]) == 0.0
    assert float(held["reward_grasp"]) == pytest.approx(0.35)
    lift = 0.35 + 0.15 * (1 - math.tanh(15 * 0.1))  # the nut 0.1 m below the 0.2 m target
    assert float(held["reward_lift"]) == pytest.approx(lift, rel=1e-5)
    d = math.hypot(*PEG_XY)
    assert float(held["reward_hover"]) == pytest.approx(lift + 0.2 * (1 - math.tanh(10 * d)), rel=1e-5)
    assert float(held["reward_staged"]) == pytest.approx(float(held["reward_hover"]))


@pytest.fixture(scope="module")
def episodes():
    """Fixed 60-step episodes of two envs under the B.3 state machine on the staged reward,
    with its parameters (``default``) and with the fingers given one control step to close
    before the lift (``waiting``; one compiled program): per step the latches, the grasp, the
    nut, the reward."""
    env = envs.make("NutAssembly", reward_type="staged")
    ctrl = envs.make_controller("NutAssembly", "state_machine")
    venv = VecEnv(env, 2, episode_length=61)

    def run(key, params):
        s = venv.reset(key)
        cs = jax.vmap(lambda _: ctrl.init_state())(jnp.arange(2))

        def body(c, k):
            s, cs = c
            a, cs = jax.vmap(lambda o, st: ctrl.step(o, st, k, params))(s.obs, cs)
            s = venv.step(s, a)
            phases = jnp.stack([cs[p] for p in ("aligned", "closed", "lifted", "released")], -1)
            return (s, cs), {"phases": phases, "grasped": s.metrics["grasped"], "success": s.metrics["is_success"],
                             "lift": s.metrics["lift"], "nut": s.obs["achieved_goal"], "goal": s.obs["desired_goal"],
                             "reward": s.reward, "staged": s.metrics["reward_staged"]}

        return jax.lax.scan(body, (s, cs), jax.random.split(key, 60))[1]

    run = jax.jit(run)
    waiting = dict(ctrl.params, grasp_steps=1.0)
    return {name: jax.device_get(run(jax.random.PRNGKey(0), p)) for name, p in (("default", ctrl.params),
                                                                                  ("waiting", waiting))}


@pytest.mark.parametrize("name", ["default", "waiting"])
def test_state_machine_latches_in_order_and_reaches_the_grasp(episodes, name):
    episode = episodes[name]
    ph = episode["phases"]  # [T, N, 4]: aligned, closed, lifted, released
    assert set(np.unique(ph)) <= {0.0, 1.0}
    assert np.all(np.diff(ph, axis=0) >= 0)  # latched
    assert np.all(ph[:, :, :-1] >= ph[:, :, 1:])  # each phase only after the one before
    assert np.all(ph[-1, :, 1] == 1)  # both reached the grasp stage
    closed = (ph[:, :, 1] > 0).argmax(axis=0)
    assert np.all(episode["grasped"][closed, np.arange(2)] == 1)  # both fingers on the nut at the close


def test_given_time_to_close_the_fingers_carry_the_nut_onto_the_peg(episodes):
    episode = episodes["waiting"]
    lifted = (episode["phases"][:, :, 2] > 0).argmax(axis=0)
    for i in range(2):
        assert np.all(episode["grasped"][lifted[i]:lifted[i] + 3, i] == 1)  # held while lifted
        assert episode["lift"][lifted[i] + 2, i] > 0.05
    assert np.all(episode["phases"][-1] == 1)
    np.testing.assert_array_equal(episode["success"][-1], [1.0, 1.0])
    # The staged reward: reaching below 0.1 before the grasp, at least 0.35 while grasped, and
    # the success bonus on top once the nut is on the peg.
    reward, grasped, success = episode["reward"], episode["grasped"], episode["success"]
    np.testing.assert_array_equal(reward, episode["staged"])
    before = np.arange(len(reward))[:, None] < (episode["phases"][:, :, 1] > 0).argmax(axis=0)[None]
    assert np.all(reward[before] <= 0.1)
    assert np.all(reward[grasped == 1] >= 0.35) and np.all(reward[success == 1] >= 1.0)
    assert np.all(np.linalg.norm(episode["nut"][-1, :, :2] - episode["goal"][-1, :, :2], axis=1) < 0.011)


def test_differentiable_state_machine_has_finite_gradients():
    ctrl = envs.make_controller("NutAssembly", "state_machine").with_differentiable()
    o = jnp.zeros(16).at[0:3].set(jnp.array([-0.1, 0.0, 1.0])).at[3].set(1.0)
    o = o.at[7:10].set(jnp.array([-0.105, -0.15, SEATED_Z])).at[10:14].set(jnp.array([0.98, 0.0, 0.0, 0.199]))
    obs = {"observation": o, "achieved_goal": o[7:10], "desired_goal": jnp.array([*PEG_XY, SEATED_Z])}

    def total(params):
        a, _ = ctrl.fn(obs, params, True, ctrl.init_state(), jax.random.PRNGKey(0))
        return jnp.sum(a)

    grads = jax.grad(total)(ctrl.params)
    assert all(np.isfinite(float(v)) for v in grads.values())
    assert abs(float(grads["xy_gain"])) > 0 and abs(float(grads["yaw_gain"])) > 0


def test_yaw_alignment_is_taken_modulo_the_octagons_symmetry():
    q0 = jnp.array([1.0, 0.0, 0.0, 0.0])
    for nut_yaw, expected in ((0.3, 0.3), (0.3 + math.pi / 4, 0.3), (-0.5, -0.5 + math.pi / 4)):
        o = jnp.zeros(16).at[3].set(1.0).at[10].set(math.cos(nut_yaw / 2)).at[13].set(math.sin(nut_yaw / 2))
        err, dist = controllers.alignment({"observation": o}, q0)
        assert float(err) == pytest.approx(expected, abs=1e-5) and float(dist) == pytest.approx(abs(expected), abs=1e-5)


# Nut dropped from 8 cm above the table (its bottom 1.5 cm above the peg's top) at two offsets
# from the peg's axis: 1.5 cm lands on the peg's rounded top and slides into the hole; 2 cm
# lodges on it.
DROPS = ((0.015, 0.0, 0.3), (0.02, 0.0, 0.3))
DROP_SUBSTEPS = 250  # 0.5 s


def _c_drop(env, dx, dy, yaw):
    m = env.mj_model
    d = mujoco.MjData(m)
    q = env._nut_q
    d.qpos[q:q + 3] = [PEG_XY[0] + dx, PEG_XY[1] + dy, TABLE_Z + 0.095]
    d.qpos[q + 3:q + 7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    d.qpos[env._finger_q] = 0.045
    d.ctrl[4:6] = 0.045
    for _ in range(DROP_SUBSTEPS):
        mujoco.mj_step(m, d)
    return d.qpos[q:q + 3].copy()


def test_mjx_agrees_with_c_mujoco_for_a_nut_dropped_over_the_peg(env):
    q = env._nut_q

    def drop(qpos):
        data = env.reset(jax.random.PRNGKey(0)).data.replace(qpos=qpos)
        data = jax.lax.fori_loop(0, DROP_SUBSTEPS, lambda _, d: mjx.step(env.mjx_model, d), data)
        return data.qpos[q:q + 3]

    starts = []
    for dx, dy, yaw in DROPS:
        qpos = np.array(env._data0.qpos)
        qpos[np.asarray(env._finger_q)] = 0.045
        qpos[q:q + 3] = [PEG_XY[0] + dx, PEG_XY[1] + dy, TABLE_Z + 0.095]
        qpos[q + 3:q + 7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        starts.append(qpos)
    mjx_nut = np.asarray(jax.jit(jax.vmap(drop))(jnp.asarray(np.stack(starts), jnp.float32)))
    c_nut = np.stack([_c_drop(env, *p) for p in DROPS])
    off_axis = lambda p: np.linalg.norm(p[:2] - np.array(PEG_XY))
    # Into the hole on both sides: seated, within the 10 mm clearance of the axis.
    for nut in (mjx_nut[0], c_nut[0]):
        assert off_axis(nut) < 0.011 and abs(nut[2] - SEATED_Z) < 1e-3
    # Lodged on both sides: resting on the peg, well above the table.
    for nut in (mjx_nut[1], c_nut[1]):
        assert nut[2] > SEATED_Z + 0.02
    np.testing.assert_allclose(mjx_nut, c_nut, atol=2e-3)


@pytest.mark.parametrize("overrides, message", [
    ({"reward_type": "shaped"}, "reward_type must be 'sparse', 'dense' or 'staged', got 'shaped'"),
    ({"nut_x_range": (0.1, 0.5)}, "nut_x_range must stay on the table"),
    ({"nut_y_range": (0.2, 0.1)}, "nut_y_range"),
    ({"height_threshold": 0.01}, "height_threshold must exceed"),
    ({"peg_x_range": (0.2, 0.45)}, "peg_x_range must stay on the table"),
    ({"episode_length": 0}, "episode_length must be a positive integer"),
    ({"reward_typ": "dense"}, "did you mean 'reward_type'"),
])
def test_a_bad_option_gives_one_clear_error(overrides, message):
    with pytest.raises(ValueError, match=message) as info:
        envs.check_options("NutAssembly", overrides)
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match=message):
        envs.make("NutAssembly", **overrides)
