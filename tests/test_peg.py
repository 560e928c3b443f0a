"""PegInHole (envs/peg): reset ranges, the observation and action layout, the success test on
constructed poses, the B.4 keyframes' constraints and cost, the keyframe controller on a fixed
batch (and C MuJoCo on it), and the options' errors."""

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import envs
from envs.peg import controllers
from envs.peg import geometry as geo
from envs.peg.options import HOLE_HALF_WIDTH, HOLE_OFFSET, PANEL_HALF_THICKNESS, PEG_LENGTH, PEG_RADIUS
from envs.peg.task import PegInHole


def test_registered_with_its_controller():
    assert "PegInHole" in envs.BUILTIN and envs.controller_names("PegInHole") == ["keyframes"]


@pytest.fixture(scope="module")
def env():
    return envs.make("PegInHole")


def angle_between(q, r):
    """Rotation angle (rad) from unit quaternion ``q`` to ``r``, ``[..., 4]``."""
    return 2 * np.arccos(np.clip(np.abs(np.sum(q * r, axis=-1)), 0.0, 1.0))


def test_reset_ranges_and_layout(env):
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(3), 64))
    o, c = np.asarray(states.obs), env.cfg
    assert env.observation_spec() == {"observation": (14,)} and o.shape == (64, 14)
    assert env.action_size == 12 and not env.goal_conditioned
    for hand, (p, q) in enumerate(((o[:, 0:3], o[:, 3:7]), (o[:, 7:10], o[:, 10:14]))):
        off = p - np.asarray(env.nominal_pos[hand])
        assert np.all(np.abs(off) <= c.position_noise + 1e-6) and np.abs(off).max() > 0.8 * c.position_noise
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-5)
        turn = angle_between(q, np.asarray(env.nominal_quat[hand]))
        assert np.all(turn <= c.rotation_noise + 1e-3) and turn.max() > 0.8 * c.rotation_noise
    grasp = jax.device_get(states.info["params"])
    assert np.all(np.abs(grasp["offset"][:, :2]) <= c.grasp_offset + 1e-7) and np.all(grasp["offset"][:, 2] == 0)
    tilt = angle_between(grasp["quat"], np.array([1.0, 0, 0, 0]))
    assert np.all(tilt <= c.grasp_tilt + 1e-3) and tilt.max() > 0.8 * c.grasp_tilt
    np.testing.assert_allclose(grasp["quat"][:, 3], 0.0, atol=1e-7)  # tilted across the peg, not about it


def test_scene_matches_the_constants(env):
    m = env.mj_model
    radius, half = m.geom("peg").size[:2]
    assert radius == pytest.approx(PEG_RADIUS) and half + radius == pytest.approx(0.5 * PEG_LENGTH)
    np.testing.assert_allclose(m.geom("peg").pos, [0, 0, 0.5 * PEG_LENGTH])
    np.testing.assert_allclose(m.site("hole").pos, [HOLE_OFFSET, 0, 0])
    low, left = m.geom("panel_low"), m.geom("panel_left")
    assert low.size[2] == pytest.approx(PANEL_HALF_THICKNESS)
    assert HOLE_OFFSET - (low.pos[0] + low.size[0]) == pytest.approx(HOLE_HALF_WIDTH)  # the opening's edges
    assert left.pos[1] - left.size[1] == pytest.approx(HOLE_HALF_WIDTH)


def measures(base, axis, centre, normal):
    return [float(x) for x in geo.peg_hole_measures(*(jnp.asarray(v, jnp.float32) for v in (base, axis, centre, normal)))]


@pytest.mark.parametrize("shift, along, tilt, success", [
    ((0, 0, 0), 0.0, 0.0, 1),         # the peg's centre in the hole
    ((0, 0.059, 0), 0.0, 0.0, 1),     # perpendicular just inside 0.06
    ((0, 0.061, 0), 0.0, 0.0, 0),     # ... just outside
    ((0, 0, 0), 0.139, 0.0, 1),       # parallel (hole ahead of the centre) just inside 0.14
    ((0, 0, 0), 0.141, 0.0, 0),       # ... outside: the tip at the panel's face, not in
    ((0, 0, 0), -0.119, 0.0, 1),      # the hole just inside -0.12 behind the centre
    ((0, 0, 0), -0.121, 0.0, 0),
    ((0, 0, 0), 0.0, math.acos(0.951), 1),  # the angle just inside cos 0.95
    ((0, 0, 0), 0.0, math.acos(0.949), 0),
])
def test_success_bounds_on_constructed_poses(env, shift, along, tilt, success):
    normal = np.array([-1.0, 0, 0])                      # the hole faces -x
    axis = np.array([math.cos(tilt), 0.0, math.sin(tilt)])  # the peg points into it
    centre = np.array([0.25, 0, 1.0])
    peg_centre = centre - along * axis + np.asarray(shift)
    base = peg_centre - 0.5 * PEG_LENGTH * axis
    parallel, perpendicular, cos = measures(base, axis, centre, normal)
    assert parallel == pytest.approx(along, abs=1e-5)
    assert cos == pytest.approx(math.cos(tilt), abs=1e-5)
    if tilt == 0.0:
        assert perpendicular == pytest.approx(np.linalg.norm(shift), abs=1e-5)
    assert float(env.success_of(parallel, perpendicular, cos)) == success


def _start_obs(env, seed, n=1):
    pos, quat = jax.vmap(env.sample_poses)(jax.random.split(jax.random.PRNGKey(seed), n))
    return jnp.concatenate([pos[:, 0], quat[:, 0], pos[:, 1], quat[:, 1]], axis=1)


def _keyframe_relations(o, plan):
    """Per keyframe: the peg's base along the hole's normal and off its axis, the cosine of the
    peg's axis and the normal; and B.4's cost of the plan."""
    def one(kf):
        base, axis = geo.peg_frame(kf[0, :3], kf[0, 3:])
        centre, normal = geo.hole_frame(kf[1, :3], kf[1, 3:])
        z = jnp.dot(base - centre, normal)
        return z, geo.norm(base - centre - z * normal), jnp.dot(axis, normal)

    return jax.vmap(one)(plan), controllers.plan_cost(o, plan)


STANDOFF = 0.05


@pytest.fixture(scope="module")
def plans(env):
    """Keyframes of 16 random starts and, last, one with the peg's base only 0.1 m in front of
    the panel: ``(obs, plan, (z, off, cos), cost, least)`` (one compiled program)."""
    obs = np.array(_start_obs(env, 7, 17))
    centre, normal = (np.asarray(x) for x in geo.hole_frame(obs[-1, 7:10], obs[-1, 10:14]))
    obs[-1, 0:3] = centre + 0.1 * normal

    def check(o):
        plan = controllers.plan_keyframes(o, jnp.float32(STANDOFF))
        centre0, _ = geo.hole_frame(o[7:10], o[10:14])
        relations, cost = _keyframe_relations(o, plan)
        return plan, relations, cost, geo.norm(o[0:3] - centre0) - 0.5 * PEG_LENGTH

    return (obs, *jax.device_get(jax.jit(jax.vmap(check))(jnp.asarray(obs))))


def test_keyframes_meet_b4_constraints_at_least_cost(plans):
    _, _, (z, off, cos), cost, least = plans
    assert np.all(z[:, :2] >= PEG_LENGTH + STANDOFF - 1e-5)  # keyframes 1, 2: in front
    assert np.all(off[:, 1:] < 1e-5) and np.all(cos[:, 1:] < -0.95)  # 2, 3: centred, antiparallel
    np.testing.assert_allclose(cos[:, 1:], -1.0, atol=1e-5)
    np.testing.assert_allclose(z[:, 2], 0.5 * PEG_LENGTH, atol=1e-5)  # 3: the centre in the hole
    # B.4's cost: where the peg starts in front nothing moves to keyframe 1, then only the
    # insertion's straight line, the least any plan can travel.
    np.testing.assert_allclose(cost[:-1], least[:-1], atol=1e-4)


def test_keyframe_one_backs_a_peg_out_to_the_standoff(plans):
    obs, plan, (z, _, _), cost, least = plans
    o, p = obs[-1], plan[-1]
    centre, normal = (np.asarray(x) for x in geo.hole_frame(o[7:10], o[10:14]))
    np.testing.assert_allclose(p[0, 0, :3], centre + (PEG_LENGTH + STANDOFF) * normal, atol=1e-5)
    np.testing.assert_allclose(p[0, 0, 3:], o[3:7], atol=1e-7)  # the start orientation kept
    backed = PEG_LENGTH + STANDOFF - 0.1
    assert cost[-1] == pytest.approx(backed + (PEG_LENGTH + STANDOFF) - 0.5 * PEG_LENGTH, abs=1e-4)


@pytest.fixture(scope="module")
def episode(env):
    """The keyframe controller on 4 fixed starts with the peg exactly in its hand, 90 steps."""
    ctrl = envs.make_controller("PegInHole", "keyframes")
    obs = _start_obs(env, 11, 4)

    def run(obs):
        pos = jnp.stack([obs[:, 0:3], obs[:, 7:10]], 1)
        quat = jnp.stack([obs[:, 3:7], obs[:, 10:14]], 1)
        s = jax.vmap(env.state_at)(pos, quat)
        cs = jax.vmap(lambda _: ctrl.init_state())(jnp.arange(4))

        def body(c, k):
            s, cs = c
            a, cs = jax.vmap(lambda o, st: ctrl.step(o, st, k))(s.obs, cs)
            s = jax.vmap(env.step)(s, a)
            return (s, cs), {"reached": jnp.stack([cs["reached1"], cs["reached2"]], -1),
                             "success": s.metrics["is_success"], "action": a, "qpos": s.data.qpos,
                             "parallel": s.metrics["parallel"], "perpendicular": s.metrics["perpendicular"],
                             "mocap_pos": s.data.mocap_pos, "mocap_quat": s.data.mocap_quat}

        out = jax.lax.scan(body, (s, cs), jax.random.split(jax.random.PRNGKey(0), 90))[1]
        return {**out, "qpos0": s.data.qpos}

    return jax.device_get(jax.jit(run)(obs))


def test_controller_passes_its_keyframes_and_inserts_the_peg(episode):
    reached = episode["reached"]  # [T, N, 2]
    assert set(np.unique(reached)) <= {0.0, 1.0}
    assert np.all(np.diff(reached, axis=0) >= 0) and np.all(reached[:, :, 0] >= reached[:, :, 1])
    assert np.all(reached[0, :, 0] == 1)  # keyframe 1 is the start (the peg starts in front)
    assert np.all(reached[15, :, 1] == 1)  # aligned and centred within 15 steps
    assert np.all(episode["success"][:30] == 0)  # not yet in the hole ...
    np.testing.assert_array_equal(episode["success"][-1], np.ones(4))  # ... and through it by the end
    # keyframe 3 puts the peg's centre at the hole's (the measures read the simulated peg)
    assert np.all(np.abs(episode["parallel"][-1]) < 1e-3) and np.all(episode["perpendicular"][-1] < 1e-3)
    assert np.all(np.abs(episode["action"]) <= 1.0)


def test_mjx_agrees_with_c_mujoco_on_the_controller_episode(env, episode):
    """C MuJoCo (float64) driven by the MJX episode's mocap targets keeps the hands within 1 mm
    and 0.01 rad of MJX's (float32) over the 90 steps (the peg exactly in its hand)."""
    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = episode["qpos0"][0]
    worst_pos, worst_rot = 0.0, 0.0
    for t in range(90):
        d.mocap_pos[:] = episode["mocap_pos"][t, 0]
        d.mocap_quat[:] = episode["mocap_quat"][t, 0]
        mujoco.mj_step(m, d, env.cfg.n_substeps)
        ref = episode["qpos"][t, 0]
        for a in (0, 7):
            worst_pos = max(worst_pos, float(np.abs(d.qpos[a:a + 3] - ref[a:a + 3]).max()))
            worst_rot = max(worst_rot, float(angle_between(d.qpos[a + 3:a + 7], ref[a + 3:a + 7])))
    assert worst_pos < 1e-3 and worst_rot < 1e-2, (worst_pos, worst_rot)


def test_differentiable_controller_has_finite_gradients(env):
    ctrl = envs.make_controller("PegInHole", "keyframes").with_differentiable()
    o = _start_obs(env, 5)[0]

    def total(params):
        a, _ = ctrl.fn(o, params, True, ctrl.init_state(), jax.random.PRNGKey(0))
        return jnp.sum(a)

    grads = jax.jit(jax.grad(total))(ctrl.params)
    assert all(np.isfinite(float(v)) for v in grads.values())
    assert abs(float(grads["rot_speed"])) > 0


@pytest.mark.parametrize("overrides, message", [
    ({"reward_type": "shaped"}, "reward_type must be 'dense' or 'sparse', got 'shaped'"),
    ({"rotation_noise": -0.1}, "rotation_noise must be a finite number >= 0"),
    ({"rotation_noise": 4.0}, "rotation_noise must be at most pi"),
    ({"parallel_low": 0.2}, "parallel_low and parallel_high must be finite numbers with low < high"),
    ({"cos_threshold": 1.5}, "cos_threshold must be below 1"),
    ({"grasp_offset": 0.1}, "grasp_offset must be at most 0.05"),
    ({"episode_length": 0}, "episode_length must be a positive integer"),
    ({"grasp_ofset": 0.0}, "did you mean 'grasp_offset'"),
])
def test_a_bad_option_gives_one_clear_error(overrides, message):
    with pytest.raises(ValueError, match=message) as info:
        envs.check_options("PegInHole", overrides)
    assert "\n" not in str(info.value) and str(info.value).count(" must ") <= 1  # one error, on one line
    with pytest.raises(ValueError, match=message):
        PegInHole(**overrides)
