"""Pusher (Chen, Dai and Kövecses' pusher paper): design, baseline controllers, residual joint
mask, config checks.

One compiled physics rollout (PusherPolicy1, 4 envs, one full episode: 2 under the open-loop
baseline, 2 under the feedback controller) is shared; the rest needs no physics compilation.
The env contract itself runs in test_envs.py.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from envs.env import VecEnv
from envs.pusher import controllers, kinematics, spec, trajectory
from rpl_jax.config import load

START = jnp.asarray(spec.START, jnp.float32)
BOX = trajectory.BoxSpec(spec.MASS, spec.FRICTION, spec.HALF_SIZE, spec.TIP_RADIUS, spec.GRAVITY)
# (final x, final y, angle range in degrees) of Policy1 and Policy2.
POLICIES = {"PusherPolicy1": (-0.5, 0.35, (20.0, 30.0)), "PusherPolicy2": (-0.5, 0.7, (-40.0, -30.0))}


def goals():
    """Final poses over both policies' angle ranges (edges and middle): ``[6, 3]``."""
    out = []
    for x, y, (lo, hi) in POLICIES.values():
        out += [(x, y, math.radians(a)) for a in (lo, 0.5 * (lo + hi), hi)]
    return jnp.asarray(out, jnp.float32)


@pytest.mark.parametrize("goal", list(goals()))
def test_trajectory_goes_start_to_goal_at_constant_rate(goal):
    np.testing.assert_allclose(trajectory.pose(START, goal, 0.0), START, atol=1e-5)
    np.testing.assert_allclose(trajectory.pose(START, goal, 1.0), goal, atol=1e-5)
    s = jnp.linspace(0.0, 1.0, 11)
    poses = jax.vmap(lambda si: trajectory.pose(START, goal, si))(s)
    # Rotation about one fixed pole: the angle is linear in time, the radius constant.
    np.testing.assert_allclose(np.diff(poses[:, 2]), (goal[2] - START[2]) / 10, rtol=1e-4)
    radius = jnp.linalg.norm(poses[:, :2] - trajectory.pole(START, goal), axis=-1)
    np.testing.assert_allclose(radius, radius[0], rtol=1e-4)
    # The design's twist is the time derivative of its pose, with omega = D / T.
    d = trajectory.desired(START, goal, 0.4, spec.DURATION, BOX, 1.0)
    h = 1e-3
    fd = (trajectory.pose(START, goal, 0.4 + h) - trajectory.pose(START, goal, 0.4 - h)) / (2 * h * spec.DURATION)
    np.testing.assert_allclose(d.twist, fd, rtol=2e-2, atol=1e-4)
    np.testing.assert_allclose(d.twist[2], (goal[2] - START[2]) / spec.DURATION, rtol=1e-5)


@pytest.mark.parametrize("goal", list(goals()))
def test_designed_force_pushes_into_the_face_along_the_motion(goal):
    plan = trajectory.body_plan(START, goal, spec.DURATION, BOX)
    fx, fy = float(plan.force[0]), float(plan.force[1])
    assert fx < 0  # unilateral: the tip can only push into the +x face
    assert abs(fy) < 0.5 * abs(fx)  # inside the tip's friction cone (mu = 0.5): no slip
    # Quasi-static: the push overcomes the floor's Coulomb friction, m a is tiny.
    assert abs(np.hypot(fx, fy) - spec.FRICTION * spec.MASS * spec.GRAVITY) < 0.05 * spec.MASS * spec.GRAVITY
    assert abs(float(plan.offset)) < spec.HALF_SIZE[1] - spec.TIP_RADIUS  # on the face, unclipped
    for s in (0.0, 0.5, 0.99):
        d = trajectory.desired(START, goal, s, spec.DURATION, BOX, 1.0)
        v = d.twist[:2]
        assert float(jnp.dot(d.force, v)) > 0.9 * float(jnp.linalg.norm(d.force) * jnp.linalg.norm(v))
    # After the push the design rests: no velocity, no force.
    rest = trajectory.desired(START, goal, 1.0, spec.DURATION, BOX, 0.0)
    np.testing.assert_array_equal(rest.force, 0.0)
    np.testing.assert_array_equal(rest.twist, 0.0)


def test_inverse_kinematics_round_trip():
    links = jnp.asarray(spec.LINKS, jnp.float32)
    tip, phi = jnp.array([-0.03, 0.51]), jnp.float32(math.pi)
    q = kinematics.inverse(tip, phi, links, spec.ELBOW)
    got, heading = kinematics.forward(q, links)
    np.testing.assert_allclose(got, tip, atol=1e-5)
    np.testing.assert_allclose(jnp.cos(heading - phi), 1.0, atol=1e-6)
    jac = jax.jacobian(lambda x: jnp.concatenate([kinematics.forward(x, links)[0], kinematics.forward(x, links)[1][None]]))(q)
    np.testing.assert_allclose(kinematics.jacobian(q, links), jac, atol=1e-5)


@pytest.fixture(scope="module")
def env1():
    return envs.make("PusherPolicy1")


def _smooth_obs(env):
    """A mid-push observation with moving joints, where the baseline is unsaturated."""
    obs = jax.jit(env.reset)(jax.random.PRNGKey(3)).obs
    o = obs["observation"].at[spec.QD].set(jnp.array([0.05, -0.08, 0.1])).at[spec.PHASE].set(0.01)
    return dict(obs, observation=o)


# The feedback law's large gains on the box pose curve it within 1e-3 of this obs: a smaller step.
@pytest.mark.parametrize("name, fn, gain, h", [("baseline", controllers.baseline_fn, "kp", 1e-3),
                                                ("feedback", controllers.feedback_fn, "k_w", 1e-4)])
def test_controller_gradient_matches_finite_differences(env1, name, fn, gain, h):
    ctrl = envs.make_controller("PusherPolicy1", name).with_differentiable()
    obs = _smooth_obs(env1)
    assert np.all(np.abs(ctrl(obs)) < 0.9)
    w = jnp.array([0.3, -0.5, 0.8])

    def f(o):
        return jnp.dot(w, ctrl(dict(obs, observation=o)))

    grad = jax.grad(f)(obs["observation"])
    assert np.all(np.isfinite(grad))
    direction = jax.random.normal(jax.random.PRNGKey(0), grad.shape)
    direction = direction.at[spec.PHASE].set(0.0)  # keep the phase off the gate
    fd = (f(obs["observation"] + h * direction) - f(obs["observation"] - h * direction)) / (2 * h)
    np.testing.assert_allclose(jnp.dot(grad, direction), fd, rtol=2e-2)
    # And w.r.t. the controller's parameters (gains, nominal box).
    pgrad = jax.grad(lambda p: jnp.dot(w, fn(obs, p, True)))(ctrl.params)
    assert all(np.all(np.isfinite(g)) for g in jax.tree_util.tree_leaves(pgrad))
    assert float(jnp.abs(pgrad[gain])) > 0


def test_feedback_controller_is_registered_and_jits(env1):
    assert envs.controller_names("PusherPolicy1") == envs.controller_names("PusherPolicy2") == ["baseline", "feedback"]
    ctrl = envs.make_controller("PusherPolicy2", "feedback")
    assert set(controllers.BASELINE_PARAMS) < set(ctrl.params) and set(controllers.BASELINE_RANGES) < set(ctrl.ranges)
    obs = _smooth_obs(env1)
    batch = jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), obs)
    out = jax.jit(jax.vmap(ctrl))(batch)
    assert out.shape == (2, 3) and np.all(np.isfinite(out)) and np.all(np.abs(out) <= 1.0)
    np.testing.assert_allclose(out[0], ctrl(obs), rtol=1e-5, atol=1e-6)


def test_residual_mask_keeps_baseline_on_other_joints(env1):
    obs = _smooth_obs(env1)
    action = jnp.array([0.7, -0.4, 1.5])
    np.testing.assert_array_equal(env1.applied_action(obs, action), jnp.clip(action, -1, 1))
    masked = envs.make("PusherPolicy1", residual_joints=[2, 1])
    base = controllers.pusher_baseline()(obs)
    got = masked.applied_action(obs, action)
    np.testing.assert_array_equal(got, jnp.array([base[0], -0.4, 1.0]))
    assert float(jnp.abs(base[0] - 0.7)) > 1e-3  # the mask made a difference
    # A residual over the feedback law gets the feedback law on the masked joints.
    masked_fb, fb = envs.make_with_controller("PusherPolicy1", "feedback", residual_joints=[2, 1])
    assert masked_fb.cfg.masked_controller == "feedback"
    got_fb = masked_fb.applied_action(obs, action)
    np.testing.assert_array_equal(got_fb, jnp.array([fb(obs)[0], -0.4, 1.0]))
    assert float(jnp.abs(fb(obs)[0] - base[0])) > 1e-4  # the two laws differ here


@pytest.fixture(scope="module")
def episodes(env1):
    """One full episode in 4 envs, the open-loop baseline in envs 0-1 and the feedback
    controller in envs 2-3 (one compile): per-step metrics ``[T, 4]``, final obs, reward."""
    venv = VecEnv(env1, 4)
    base, feedback = controllers.pusher_baseline(), controllers.pusher_feedback()
    closed = jnp.arange(4)[:, None] >= 2

    def run(key):
        s = venv.reset(key)

        def body(s, _):
            action = jnp.where(closed, jax.vmap(feedback)(s.obs), jax.vmap(base)(s.obs))
            nxt = venv.step(s, action)
            return nxt, (nxt.metrics, nxt.info["final_obs"]["achieved_goal"], nxt.reward)

        return jax.lax.scan(body, s, None, length=env1.episode_length)[1]

    return jax.device_get(jax.jit(run)(jax.random.PRNGKey(0)))


def _envs(episode, index):
    return jax.tree_util.tree_map(lambda x: x[:, index], episode)


@pytest.fixture(scope="module")
def baseline_episode(episodes):
    return _envs(episodes, slice(0, 2))


def test_baseline_pushes_box_toward_goal(baseline_episode):
    metrics, achieved, reward = baseline_episode
    trans, rot = metrics["translation_error_pct"], metrics["rotation_error_pct"]
    assert trans[0].min() > 95  # starts (almost) the whole way away
    # Measured: ~10.5 % and ~140 % (the position-control baseline turns the box the wrong way,
    # seed: 25 % and 80 %); the bands catch a broken model, design or controller.
    assert np.all((trans[-1] > 2) & (trans[-1] < 25))
    assert np.all((rot[-1] > 60) & (rot[-1] < 250))
    assert np.all(np.diff(achieved[::50, :, 0], axis=0) < 0)  # the box keeps moving towards -x
    # The tip stays in contact and roughly applies the designed force.
    assert np.all(metrics["mean_force_error"][-1] < 1.0)
    assert np.all(metrics["is_success"] == 0)
    np.testing.assert_array_equal(reward, metrics["is_success"] - 1.0)  # sparse default


def test_feedback_controller_corrects_the_rotation(episodes):
    metrics, achieved, _ = _envs(episodes, slice(2, 4))
    trans, rot = metrics["translation_error_pct"], metrics["rotation_error_pct"]
    # Closing the loop on the observed box pose turns the box the right way: the open-loop
    # baseline ends > 60 % off in rotation (test above); measured here ~5.5 % and ~4 % (100
    # episodes: 4.9 % and 3.5 % on average, at most ~7 % each over 50).
    assert np.all(trans[-1] < 10) and np.all(rot[-1] < 12)
    assert np.all(np.diff(achieved[::50, :, 0], axis=0) < 0)
    assert np.all(metrics["mean_force_error"][-1] < 1.5)
    assert np.all(metrics["is_success"][-1] == 1)  # both final errors under 10 %


def test_force_reward_is_not_relabelable():
    env = envs.make("PusherPolicy2", reward_type="force")
    with pytest.raises(ValueError, match="her.strategy=none"):
        env.compute_reward(jnp.zeros(3), jnp.ones(3))


@pytest.mark.parametrize("override, needle", [
    ({"final_angle_range": (-10.0, 10.0)}, "final_angle_range"),
    ({"final_angle_range": (30.0, 20.0)}, "final_angle_range"),
    ({"residual_joints": (0, 3)}, "residual_joints"),
    ({"residual_joints": ()}, "residual_joints"),
    ({"masked_controller": "pd"}, "masked_controller must be one of"),
    ({"reward_type": "forces"}, "reward_type"),
    ({"mass_range": (0.0, 1.0)}, "mass_range"),
    ({"n_substeps": 0}, "n_substeps"),
    ({"final_position": (0.1,)}, "final_position"),
    ({"residual_joint": (1,)}, "did you mean 'residual_joints'"),
])
def test_bad_config_raises_one_clear_error(override, needle):
    with pytest.raises(ValueError, match=needle):
        envs.make("PusherPolicy1", **override)


def test_a_stateful_controller_cannot_drive_the_masked_joints(monkeypatch):
    # The masked joints' law is called without controller state: a stateful one is refused.
    import envs as registry

    table = dict(registry._CONTROLLERS["PusherPolicy1"], sticky="envs.fetch.controllers_slide_pick:pick_sticky")
    monkeypatch.setitem(registry._CONTROLLERS, "PusherPolicy1", table)
    with pytest.raises(ValueError, match=r"stateless controllers \['baseline', 'feedback'\], got 'sticky'"):
        envs.make("PusherPolicy1", masked_controller="sticky")


@pytest.mark.parametrize("policy", [1, 2])
def test_seed_configs_load(policy):
    cfg = load(f"configs/pusher/policy{policy}_ddpg.yaml")
    assert (cfg.algo.hidden, cfg.algo.depth, cfg.algo.actor_lr, cfg.algo.critic_lr) == (32, 3, 1e-3, 1e-3)
    assert cfg.algo.residual and cfg.env.controller == "baseline" and cfg.train.her.strategy == "none"
    env = envs.make(cfg.env.name, **cfg.env.overrides)
    assert env.episode_length == 500 and env.cfg.reward_type == "force"


def test_controllers_design_against_the_tasks_push_duration():
    # The task's phase and reward design use env.push_duration; the controllers' design must too.
    env, ctrl = envs.make_with_controller("PusherPolicy1", "baseline", push_duration=4.0)
    assert ctrl.params["duration"] == 4.0 == env.cfg.push_duration
    env, ctrl = envs.make_with_controller("PusherPolicy1", "feedback", push_duration=4.0, residual_joints=(0, 1))
    assert ctrl.params["duration"] == 4.0 and env._baseline.params["duration"] == 4.0  # the masked joint's too
    assert envs.make_with_controller("PusherPolicy1", "baseline")[1].params["duration"] == spec.DURATION


def test_randomised_box_mass_gets_mj_setconsts_inverse_weights():
    # MJX scales a contact's softness by invweight0: a 0.5 kg or 2 kg box must get what
    # mj_setConst computes for it (armature included), not the nominal 1 kg box's.
    import copy

    import mujoco

    env = envs.make("PusherPolicy1", mass_range=(0.5, 2.0))
    b, dofs = env._box_body, env._box_dofs
    for mass in (0.5, 2.0):
        mx = env.model_for({"mass": jnp.float32(mass), "friction": jnp.float32(0.3)})
        ref = copy.deepcopy(env.mj_model)
        ref.body_mass[b], ref.body_inertia[b] = mass, np.asarray(mx.body_inertia[b])
        mujoco.mj_setConst(ref, mujoco.MjData(ref))
        np.testing.assert_allclose(mx.body_invweight0[b], ref.body_invweight0[b], rtol=1e-5)
        np.testing.assert_allclose(mx.dof_invweight0[dofs], ref.dof_invweight0[dofs], rtol=1e-5)
        assert not np.allclose(mx.dof_invweight0[dofs], env.mjx_model.dof_invweight0[dofs], rtol=1e-2)
    nominal = envs.make("PusherPolicy1")
    np.testing.assert_array_equal(nominal.model_for({}).dof_invweight0, nominal.mjx_model.dof_invweight0)
    np.testing.assert_array_equal(nominal.model_for({}).body_invweight0, nominal.mjx_model.body_invweight0)
