"""PegInHole (envs/peg): reset ranges, the observation and action layout, the success test on
constructed poses, the B.4 keyframes' constraints and cost, the keyframe controller on a fixed
batch, and the options' errors."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from envs.peg import controllers
from envs.peg import geometry as geo
from envs.peg.options import HOLE_HALF_WIDTH, HOLE_OFFSET, PANEL_HALF_THICKNESS, PEG_LENGTH, PEG_RADIUS
from envs.peg.task import PegInHole


@pytest.fixture(scope="module", autouse=True)
def registered():
    envs.register("PegInHole", "envs.peg.task:PegInHole", {"keyframes": "envs.peg.controllers:peg_keyframes"})


@pytest.fixture(scope="module")
def env(registered):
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
    grasp = jax.device_get(states.info["grasp"])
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


def test_measures_of_a_simulated_pose(env):
    """The peg placed through the hole by the hands' poses reads parallel 0, perpendicular 0."""
    plan = controllers.plan_keyframes(_start_obs(env, 0)[0], jnp.float32(0.05))
    s = jax.jit(env.state_at)(plan[2, :, :3], plan[2, :, 3:])
    assert float(s.metrics["is_success"]) == 1.0
    assert abs(float(s.metrics["parallel"])) < 1e-4 and float(s.metrics["perpendicular"]) < 1e-4


def _start_obs(env, seed, n=1):
    pos, quat = jax.vmap(env.sample_poses)(jax.random.split(jax.random.PRNGKey(seed), n))
    return jnp.concatenate([pos[:, 0], quat[:, 0], pos[:, 1], quat[:, 1]], axis=1)


def test_keyframes_meet_b4_constraints_at_least_cost(env):
    obs = _start_obs(env, 7, 16)
    standoff = 0.05
    plans = jax.vmap(lambda o: controllers.plan_keyframes(o, jnp.float32(standoff)))(obs)
    for o, plan in zip(np.asarray(obs), np.asarray(plans)):
        rel = []
        for k in range(3):
            base, axis = geo.peg_frame(plan[k, 0, :3], plan[k, 0, 3:])
            centre, normal = geo.hole_frame(plan[k, 1, :3], plan[k, 1, 3:])
            # the peg's base in the hole's frame: along the normal, and off the axis
            d = np.asarray(base - centre)
            z = float(np.dot(d, normal))
            rel.append((z, np.linalg.norm(d - z * np.asarray(normal)), float(np.dot(axis, normal))))
        assert rel[0][0] >= PEG_LENGTH + standoff - 1e-5 and rel[1][0] >= PEG_LENGTH + standoff - 1e-5
        for z, off, cos in rel[1:]:
            assert off < 1e-5 and cos < -0.95 and cos == pytest.approx(-1.0, abs=1e-5)  # centred, antiparallel
        assert rel[2][0] == pytest.approx(0.5 * PEG_LENGTH, abs=1e-5)  # inserted: the centre in the hole
        # B.4's cost: nothing moves to keyframe 1 here (the peg starts in front), then only the
        # insertion's straight line, the least any plan can travel.
        centre0, _ = geo.hole_frame(o[7:10], o[10:14])
        least = np.linalg.norm(o[0:3] - np.asarray(centre0)) - 0.5 * PEG_LENGTH
        assert float(controllers.plan_cost(jnp.asarray(o), jnp.asarray(plan))) == pytest.approx(least, abs=1e-4)


def test_keyframe_one_backs_a_peg_out_from_behind_the_panel(env):
    o = np.array(_start_obs(env, 1)[0])
    centre, normal = (np.asarray(x) for x in geo.hole_frame(o[7:10], o[10:14]))
    o[0:3] = centre + 0.1 * normal  # the peg's base only 0.1 m in front
    plan = np.asarray(controllers.plan_keyframes(jnp.asarray(o), jnp.float32(0.05)))
    np.testing.assert_allclose(plan[0, 0, :3], centre + (PEG_LENGTH + 0.05) * normal, atol=1e-5)
    np.testing.assert_allclose(plan[0, 0, 3:], o[3:7], atol=1e-7)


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
                             "success": s.metrics["is_success"], "action": a}

        return jax.lax.scan(body, (s, cs), jax.random.split(jax.random.PRNGKey(0), 90))[1]

    return jax.device_get(jax.jit(run)(obs))


def test_controller_passes_its_keyframes_and_inserts_the_peg(episode):
    reached = episode["reached"]  # [T, N, 2]
    assert set(np.unique(reached)) <= {0.0, 1.0}
    assert np.all(np.diff(reached, axis=0) >= 0) and np.all(reached[:, :, 0] >= reached[:, :, 1])
    assert np.all(reached[0, :, 0] == 1)  # keyframe 1 is the start (the peg starts in front)
    assert np.all(reached[15, :, 1] == 1)  # aligned and centred within 15 steps
    assert np.all(episode["success"][:30] == 0)  # not yet in the hole ...
    np.testing.assert_array_equal(episode["success"][-1], np.ones(4))  # ... and through it by the end
    assert np.all(np.abs(episode["action"]) <= 1.0)


def test_differentiable_controller_has_finite_gradients(env):
    ctrl = envs.make_controller("PegInHole", "keyframes").with_differentiable()
    o = _start_obs(env, 5)[0]

    def total(params):
        cs = ctrl.init_state()
        a, cs = ctrl.fn(o, params, True, cs, jax.random.PRNGKey(0))
        a, _ = ctrl.fn(o + 0.01, params, True, cs, jax.random.PRNGKey(0))
        return jnp.sum(a)

    grads = jax.grad(total)(ctrl.params)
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
