"""Fetch-style tasks: controllers, randomisation, agreement with C MuJoCo, bad input."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

import envs
from envs.env import VecEnv
from rpl_jax.rollout import controller_policy, make_episode_fn


@pytest.mark.parametrize(
    "env_name, controller, band",
    [("FetchReach", "p", (0.95, 1.0)), ("FetchPush", "imperfect", (0.6, 1.0))],
)
def test_controller_success_in_band(env_name, controller, band):
    env, ctrl = envs.make_with_controller(env_name, controller)
    policy, s0 = controller_policy(ctrl)
    out = make_episode_fn(VecEnv(env, 32), policy, s0)(jax.random.PRNGKey(3))
    rate = float(np.mean(out["success"]))
    assert band[0] <= rate <= band[1], rate


def test_slippery_controller_sets_low_friction():
    env, ctrl = envs.make_with_controller("FetchPush", "slippery")
    assert env.cfg.friction_range == (0.1, 0.1)
    assert ctrl.fn is envs.make_controller("FetchPush", "imperfect").fn
    # User overrides win over the controller's setting.
    env2, _ = envs.make_with_controller("FetchPush", "slippery", friction_range=(0.2, 0.3))
    assert env2.cfg.friction_range == (0.2, 0.3)


def _push_obs(grip, obj, goal):
    o = jnp.zeros(25).at[0:3].set(grip).at[3:6].set(obj).at[6:9].set(jnp.asarray(obj) - jnp.asarray(grip))
    return {"observation": o, "achieved_goal": jnp.asarray(obj), "desired_goal": jnp.asarray(goal)}


@pytest.mark.parametrize("controller", ["imperfect", "slippery"])
def test_differentiable_controller_has_finite_gradients(controller):
    ctrl = envs.make_controller("FetchPush", controller).with_differentiable()
    params = jax.tree_util.tree_map(jnp.float32, ctrl.params)
    cases = [  # travel, descend, push
        _push_obs([1.34, 0.75, 0.55], [1.30, 0.80, 0.425], [1.25, 0.70, 0.425]),
        _push_obs([1.335, 0.835, 0.475], [1.30, 0.80, 0.425], [1.25, 0.75, 0.425]),
        _push_obs([1.333, 0.833, 0.425], [1.30, 0.80, 0.425], [1.25, 0.75, 0.425]),
    ]
    for obs in cases:
        f = lambda p, o: jnp.sum(ctrl(o, p) ** 2)
        g_params, g_obs = jax.grad(f, argnums=(0, 1))(params, obs)
        for leaf in jax.tree_util.tree_leaves((g_params, g_obs)):
            assert np.all(np.isfinite(leaf))
        assert any(np.any(np.abs(l) > 0) for l in jax.tree_util.tree_leaves(g_obs))
    # Hard and smooth versions agree away from phase boundaries.
    hard = envs.make_controller("FetchPush", controller)
    np.testing.assert_allclose(hard(cases[0]), ctrl(cases[0]), atol=1e-3)


def test_reach_controller_gradient_matches_finite_difference():
    ctrl = envs.make_controller("FetchReach", "p")
    obs = {"observation": jnp.zeros(10).at[0:3].set(jnp.array([1.3, 0.75, 0.7])),
           "achieved_goal": jnp.array([1.3, 0.75, 0.7]), "desired_goal": jnp.array([1.31, 0.76, 0.69])}
    f = lambda gain: jnp.sum(ctrl(obs, {"gain": gain})[:3])
    g = jax.grad(f)(jnp.float32(1.0))
    fd = (f(jnp.float32(1.01)) - f(jnp.float32(0.99))) / 0.02
    np.testing.assert_allclose(g, fd, rtol=1e-2)


def test_randomisation_is_driven_by_the_key_and_within_ranges():
    env = envs.make("FetchPush", friction_range=(0.2, 0.9), mass_range=(1.0, 3.0), size_range=(0.02, 0.03))
    params = jax.vmap(env._sample_params)(jax.random.split(jax.random.PRNGKey(0), 256))
    for name, (lo, hi) in (("friction", (0.2, 0.9)), ("mass", (1.0, 3.0)), ("size", (0.02, 0.03))):
        v = np.asarray(params[name])
        assert v.min() >= lo and v.max() <= hi and v.std() > 0
    again = jax.vmap(env._sample_params)(jax.random.split(jax.random.PRNGKey(0), 256))
    np.testing.assert_array_equal(params["mass"], again["mass"])
    model = env.model_for(jax.tree_util.tree_map(lambda x: x[0], params))
    assert float(model.body_mass[env._obj_body]) == pytest.approx(float(params["mass"][0]))
    assert float(model.pair_friction[env._table_pair, 0]) == pytest.approx(float(params["friction"][0]))
    # Objects rest on the table whatever their size.
    state = jax.jit(env.reset)(jax.random.PRNGKey(5))
    size = float(state.info["params"]["size"])
    assert float(state.obs["achieved_goal"][2]) == pytest.approx(0.4 + size, abs=1e-6)
    assert float(state.obs["desired_goal"][2]) == pytest.approx(0.4 + size, abs=1e-6)


def test_goal_and_object_sampling_follow_fetch():
    env = envs.make("FetchPush")
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(1), 256))
    grip = np.asarray(env.initial_gripper)
    obj = np.asarray(states.obs["achieved_goal"])
    goal = np.asarray(states.obs["desired_goal"])
    d_xy = np.linalg.norm(obj[:, :2] - grip[:2], axis=1)
    assert d_xy.min() >= 0.1 - 1e-6
    assert np.all(np.abs(obj[:, :2] - grip[:2]) <= 0.15 + 1e-6)
    assert np.all(np.abs(goal[:, :2] - grip[:2]) <= 0.15 + 1e-6)
    np.testing.assert_allclose(np.asarray(states.obs["observation"][:, 0:3]), np.broadcast_to(grip, (256, 3)), atol=2e-3)


@pytest.mark.parametrize(
    "gap_y, ctrl_dy, atol",
    [
        # Gripper travelling while the box rests on the table (box-table contacts only).
        (0.2, 0.0, 1e-3),
        # Gripper pushing the box 2 cm: friction makes the box's yaw sensitive to float32
        # round-off (the largest gap is in the quaternion), so positions agree to 1 cm.
        (0.045, 0.02, 1e-2),
    ],
)
def test_mjx_agrees_with_c_mujoco_over_100_steps(gap_y, ctrl_dy, atol):
    env = envs.make("FetchPush")
    m = env.mj_model
    d = mujoco.MjData(m)
    q = env._obj_qadr
    d.qpos[q:q + 3] = [1.3419, 0.7491 + gap_y, 0.425]
    d.qpos[q + 3] = 1.0
    d.qpos[0:3] = [0.0419, -0.0009, -0.175]  # grip site at (1.3419, 0.7491, 0.425)
    d.ctrl[0:3] = [0.0419 + 0.05 * (ctrl_dy == 0), -0.0009 + ctrl_dy, -0.175]
    mujoco.mj_forward(m, d)
    dx = mjx.put_data(m, d)
    step = jax.jit(mjx.step)
    for _ in range(100):
        mujoco.mj_step(m, d)
        dx = step(env.mjx_model, dx)
    assert d.ncon > 0  # the comparison covers contact
    np.testing.assert_allclose(np.asarray(dx.qpos), d.qpos, atol=atol)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: envs.make("FetchPsh"), "unknown env 'FetchPsh'.*valid: .*FetchPush"),
        (lambda: envs.make_controller("FetchPush", "perfect"), "unknown controller.*valid: imperfect, slippery"),
        (lambda: envs.make("FetchPush", friction_range=(-0.1, 1.0)), "friction_range must be >= 0"),
        (lambda: envs.make("FetchPush", mass_range=(-1.0, 2.0)), "mass_range"),
        (lambda: envs.make("FetchPush", mass_range=(3.0, 2.0)), "low <= high"),
        (lambda: envs.make("FetchPush", frction_range=(0.1, 1.0)), "did you mean 'friction_range'"),
        (lambda: envs.make("FetchPush", reward_type="shaped"), "reward_type must be 'sparse' or 'dense'"),
        (lambda: VecEnv(envs.make("FetchReach"), 0), "num_envs must be a positive integer, got 0"),
        (lambda: VecEnv(envs.make("FetchReach"), -3), "num_envs must be a positive integer"),
    ],
)
def test_bad_input_fails_clearly_before_compiling(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_wrong_action_shape_is_rejected_at_trace_time():
    venv = VecEnv(envs.make("FetchReach"), 2)
    state = jax.eval_shape(venv.reset, jax.random.PRNGKey(0))  # abstract: nothing is compiled or run
    with pytest.raises(ValueError, match=r"action has shape \(2, 3\), expected \(2, 4\)"):
        jax.eval_shape(venv.step, state, jnp.zeros((2, 3)))


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(b):
    c, s = np.cos(b), np.sin(b)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(c_):
    c, s = np.cos(c_), np.sin(c_)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_object_rotation_and_angular_velocity_follow_fetchs_frames():
    # A tilted, spinning box: object_rot (obs 11:14) are Fetch's Euler angles,
    # xmat = Rx(a) Ry(b) Rz(c), and object_velr (obs 17:20) is the world-frame angular
    # velocity (C MuJoCo's mj_objectVelocity) times dt; a free joint's qvel holds it in the
    # body's frame, which differs as soon as the box is not upright.
    env = envs.make("FetchPush")
    m, q, v = env.mj_model, env._obj_qadr, env._obj_vadr
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    goal = jnp.asarray([1.3, 0.75, 0.425])
    obs_fn = jax.jit(lambda dx: env._obs(dx, goal)["observation"])
    for _ in range(4):
        quat = rng.normal(size=4)
        d.qpos[q:q + 3] = [1.3, 0.8, 0.5]
        d.qpos[q + 3:q + 7] = quat / np.linalg.norm(quat)
        d.qvel[v + 3:v + 6] = rng.normal(size=3)
        mujoco.mj_forward(m, d)
        obs = np.asarray(obs_fn(mjx.put_data(m, d)))
        a, b, c = obs[11:14]
        assert abs(b) <= np.pi / 2
        np.testing.assert_allclose(_rx(a) @ _ry(b) @ _rz(c), d.xmat[env._obj_body].reshape(3, 3), atol=1e-5)
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, env._obj_body, vel, 0)
        np.testing.assert_allclose(obs[17:20], vel[:3] * env.dt, atol=1e-6)
        assert not np.allclose(obs[17:20], d.qvel[v + 3:v + 6] * env.dt, atol=1e-3)  # the body frame differs


@pytest.mark.parametrize("name", ["FetchPush", "FetchSlide"])
def test_randomised_object_gets_mj_setconsts_inverse_weights(name):
    # MJX scales a contact's softness by the bodies' invweight0: a heavier or larger box must
    # get what mj_setConst computes for it, not the nominal box's.
    import copy

    env = envs.make(name, mass_range=(1.0, 3.0), size_range=(0.02, 0.03))
    b, v = env._obj_body, env._obj_vadr
    for mass, size in [(1.0, 0.02), (3.0, 0.03)]:
        mx = env.model_for({"mass": jnp.float32(mass), "size": jnp.float32(size), "friction": jnp.float32(0.5)})
        ref = copy.deepcopy(env.mj_model)
        ref.body_mass[b], ref.body_inertia[b] = mass, np.asarray(mx.body_inertia[b])
        mujoco.mj_setConst(ref, mujoco.MjData(ref))
        np.testing.assert_allclose(mx.body_invweight0[b], ref.body_invweight0[b], rtol=1e-5)
        np.testing.assert_allclose(mx.dof_invweight0[v:v + 6], ref.dof_invweight0[v:v + 6], rtol=1e-5)
        assert not np.allclose(mx.body_invweight0[b], env.mjx_model.body_invweight0[b], rtol=1e-2)
    nominal = envs.make(name).model_for({})  # the nominal box keeps the model's exact values
    np.testing.assert_array_equal(nominal.body_invweight0, env.mjx_model.body_invweight0)
    np.testing.assert_array_equal(nominal.dof_invweight0, env.mjx_model.dof_invweight0)
