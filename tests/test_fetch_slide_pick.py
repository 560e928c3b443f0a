"""FetchSlide and FetchPickAndPlace: controller success, grasp, reach, Sticky's state, gradients."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from envs.env import VecEnv
from envs.fetch.base import TABLE_Z

N = 32


def _trajectory(env_name, controller, n=N, key=3):
    """One episode in each of ``n`` envs: per-step obs ``[T, n, ...]`` and final metrics."""
    env, ctrl = envs.make_with_controller(env_name, controller)
    venv = VecEnv(env, n)

    def run(k):
        k0, k1 = jax.random.split(k)
        state = venv.reset(k0)
        cstate = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + x.shape), ctrl.init_state())

        def body(carry, kk):
            s, c = carry
            a, c = jax.vmap(ctrl.step)(s.obs, c, jax.random.split(kk, n))
            s = venv.step(s, a)
            return (s, c), (s.info["final_obs"], s.metrics["is_success"])

        _, (obs, success) = jax.lax.scan(body, (state, cstate), jax.random.split(k1, venv.episode_length))
        return obs, success[-1]

    obs, success = jax.device_get(jax.jit(run)(jax.random.PRNGKey(key)))
    return env, obs, success


@pytest.fixture(scope="module")
def slap_run():
    return _trajectory("FetchSlide", "slap")


@pytest.fixture(scope="module")
def slap_tuned_run():
    return _trajectory("FetchSlide", "slap_tuned")


@pytest.fixture(scope="module")
def perfect_run():
    return _trajectory("FetchPickAndPlace", "perfect")


def test_slap_success_in_band(slap_run):
    # Measured 0.19 over 1,000 episodes (0.20 on the real env; benchmarks/RESULTS.md): imperfect, not broken.
    _, _, success = slap_run
    assert 0.05 <= float(np.mean(success)) <= 0.6


def test_slap_tuned_success_in_band(slap_tuned_run):
    # Measured 0.46 over 1,000 episodes (benchmarks/RESULTS.md); the 32 here have a standard
    # error of ~0.085.
    env, obs, success = slap_tuned_run
    assert float(np.mean(success)) >= 0.15
    assert np.abs(obs["observation"][:, :, 11:13]).max() < 0.5  # the puck slides on its base
    m = env.mj_model
    assert obs["observation"][:, :, 0].max() <= m.body("gripper").pos[0] + m.jnt_range[m.joint("grip_x").id, 1] + 2e-3


def test_pyramid_launch_stops_the_puck_at_the_goal():
    """Under the pyramidal cone the friction acts along the faster axis (mu g), then along the
    diagonal (mu g / sqrt 2): integrate that law from the planned launch and land on the goal."""
    from envs.fetch.controllers_slide_pick import _pyramid_launch
    mu, dt = 0.1, 1e-4
    for to_goal in ([0.5, 0.1], [0.3, -0.25], [-0.1, 0.4], [0.6, 0.0]):
        v = np.asarray(_pyramid_launch(jnp.asarray(to_goal), mu), np.float64)
        p = np.zeros(2)
        while np.linalg.norm(v) > 1e-4:
            ax, ay = abs(v[0]), abs(v[1])
            if abs(ax - ay) < 1e-3 * max(ax, ay):
                acc = -mu * 9.81 / 2 * np.sign(v)
            elif ax > ay:
                acc = np.array([-mu * 9.81 * np.sign(v[0]), 0.0])
            else:
                acc = np.array([0.0, -mu * 9.81 * np.sign(v[1])])
            v_new = v + acc * dt
            v_new[np.sign(v_new) != np.sign(v)] = 0.0
            p += 0.5 * (v + v_new) * dt
            v = v_new
        np.testing.assert_allclose(p, to_goal, atol=3e-3)


def test_slide_puck_rests_upright_and_slides_without_tipping(slap_run):
    env, obs, _ = slap_run
    o = obs["observation"]
    # Rests on its base; observed 6.5 mm lower, where the real puck rests in the real table.
    np.testing.assert_allclose(o[0, :, 5], TABLE_Z + 0.02 - 0.0065, atol=2e-3)
    moved = np.linalg.norm(o[-1, :, 3:5] - o[0, :, 3:5], axis=-1) > 0.05
    assert moved.mean() > 0.8  # the strikes land
    assert np.abs(o[:, :, 11:13]).max() < 0.5  # roll/pitch: the puck slides on its base


def test_slide_goals_are_out_of_the_grippers_reach(slap_run):
    env, obs, _ = slap_run
    m = env.mj_model
    grip_x_max = m.body("gripper").pos[0] + m.jnt_range[m.joint("grip_x").id, 1]
    # The farthest a puck can be carried: against the pads' face at the joint limit (the real
    # arm's reach, 1.43), so about 30 % of the goals (x up to 1.69) need a strike.
    carried_x_max = grip_x_max + 0.0135 + 0.025
    sample = jax.jit(jax.vmap(lambda k: env._sample_goal(k, env._sample_params(k))))
    goals = np.asarray(sample(jax.random.split(jax.random.PRNGKey(0), 512)))
    out_of_reach = goals[:, 0] > carried_x_max + env.cfg.distance_threshold
    assert 0.2 < out_of_reach.mean() < 0.4
    assert goals[:, 0].max() > carried_x_max + 0.15
    # The joint limit holds while the controller strikes at full speed.
    assert obs["observation"][:, :, 0].max() <= grip_x_max + 2e-3


def test_perfect_pick_and_place_succeeds(perfect_run):
    _, _, success = perfect_run
    assert float(np.mean(success)) >= 0.9


def test_grasp_holds_the_box_when_lifted(perfect_run):
    env, obs, _ = perfect_run
    o, goal = obs["observation"], obs["desired_goal"][-1]
    lifted = goal[:, 2] > TABLE_Z + 0.025 + 0.1
    assert lifted.sum() >= 4
    box_z, rel = o[-1, lifted, 5], np.linalg.norm(o[-10:, lifted, 6:9], axis=-1)
    np.testing.assert_allclose(box_z, goal[lifted, 2], atol=0.03)
    assert rel.max() < 0.02  # the box stays between the fingers while carried and held
    assert env.cfg.mass_range == (2.0, 2.0)


def _pick_obs(grip, obj, goal, fingers=(0.05, 0.05)):
    o = (jnp.zeros(25).at[0:3].set(jnp.asarray(grip)).at[3:6].set(jnp.asarray(obj))
         .at[6:9].set(jnp.asarray(obj) - jnp.asarray(grip)).at[9:11].set(jnp.asarray(fingers)))
    return {"observation": o, "achieved_goal": jnp.asarray(obj), "desired_goal": jnp.asarray(goal)}


def test_sticky_repeats_previous_action_at_its_rate_and_is_pure():
    ctrl = envs.make_controller("FetchPickAndPlace", "sticky")
    perfect = envs.make_controller("FetchPickAndPlace", "perfect")
    steps = 20000  # the rate's standard error is then 0.0035, a sixth of the +-0.02 band
    grips = jax.random.uniform(jax.random.PRNGKey(0), (steps, 3), minval=-0.3, maxval=0.3) + jnp.array([1.3, 0.75, 0.7])
    obj, goal = jnp.array([1.3, 0.75, 0.425]), jnp.array([1.35, 0.8, 0.6])

    @jax.jit
    def run(key):
        def body(c, x):
            grip, k = x
            obs = _pick_obs(grip, obj, goal)
            a, c2 = ctrl.step(obs, c, k)
            return c2, (a, c["prev"], perfect(obs))
        _, out = jax.lax.scan(body, ctrl.init_state(), (grips, jax.random.split(key, steps)))
        return out

    actions, prev, fresh = jax.device_get(run(jax.random.PRNGKey(1)))
    repeated = np.all(actions == prev, axis=1) & ~np.all(actions == fresh, axis=1)
    assert np.all(actions[0] == fresh[0])  # nothing to repeat at an episode's start
    assert np.all(np.all(actions == prev, axis=1) | np.all(actions == fresh, axis=1))
    # Where the previous and the fresh action coincide a repeat cannot be seen; the draw does
    # not depend on that, so the rate is measured over the steps where they differ.
    visible = ~np.all(prev == fresh, axis=1)[1:]
    assert visible.mean() > 0.5
    assert repeated[1:][visible].mean() == pytest.approx(0.5, abs=0.02)
    again, _, _ = jax.device_get(run(jax.random.PRNGKey(1)))
    np.testing.assert_array_equal(actions, again)
    other, _, _ = jax.device_get(run(jax.random.PRNGKey(2)))
    assert not np.array_equal(actions, other)


def _slide_obs(grip, puck, goal):
    o = jnp.zeros(25).at[0:3].set(jnp.asarray(grip)).at[3:6].set(jnp.asarray(puck))
    return {"observation": o, "achieved_goal": jnp.asarray(puck), "desired_goal": jnp.asarray(goal)}


def _slide_state(ctrl, puck0, armed, t):
    s = ctrl.init_state()
    return {**s, "puck0": jnp.asarray(puck0), "latched": jnp.float32(1.0), "armed": jnp.float32(armed),
            "t": jnp.float32(t)}


PUCK, GOAL = [1.30, 0.75, 0.42], [1.80, 0.80, 0.42]
GRAD_CASES = {
    # controller: [(obs, cstate-builder)] covering approach, descent and strike/push.
    ("FetchSlide", "slap"): [
        (_slide_obs([1.34, 0.75, 0.535], PUCK, GOAL), lambda c: c.init_state()),
        (_slide_obs([1.216, 0.742, 0.47], PUCK, GOAL), lambda c: _slide_state(c, PUCK, 0.0, 0.0)),
        (_slide_obs([1.24, 0.744, 0.412], PUCK, GOAL), lambda c: _slide_state(c, PUCK, 1.0, 2.0)),
    ],
    ("FetchSlide", "slap_tuned"): [
        (_slide_obs([1.34, 0.75, 0.535], PUCK, GOAL), lambda c: c.init_state()),
        (_slide_obs([1.266, 0.742, 0.412], PUCK, GOAL), lambda c: _slide_state(c, PUCK, 0.0, 0.0)),
        (_slide_obs([1.267, 0.742, 0.412], PUCK, GOAL), lambda c: _slide_state(c, PUCK, 1.0, 0.0)),
    ],
    ("FetchSlide", "friction"): [
        (_slide_obs([1.34, 0.75, 0.535], PUCK, GOAL), lambda c: c.init_state()),
        (_slide_obs([1.28, 0.748, 0.412], PUCK, GOAL), lambda c: _slide_state(c, PUCK, 1.0, 3.0)),
    ],
    ("FetchPickAndPlace", "perfect"): [
        (_pick_obs([1.34, 0.75, 0.625], [1.30, 0.80, 0.425], GOAL), None),
        (_pick_obs([1.30, 0.80, 0.47], [1.30, 0.80, 0.425], GOAL), None),
        (_pick_obs([1.30, 0.80, 0.43], [1.30, 0.80, 0.425], [1.3, 0.7, 0.6], (0.022, 0.022)), None),
    ],
    ("FetchPickAndPlace", "sticky"): [
        (_pick_obs([1.34, 0.75, 0.625], [1.30, 0.80, 0.425], GOAL), lambda c: c.init_state()),
    ],
}


@pytest.mark.parametrize("env_name, name", list(GRAD_CASES))
def test_differentiable_controllers_have_finite_gradients(env_name, name):
    ctrl = envs.make_controller(env_name, name).with_differentiable()
    hard = envs.make_controller(env_name, name)
    params = jax.tree_util.tree_map(jnp.float32, ctrl.params)
    key = jax.random.PRNGKey(0)
    for i, (obs, make_state) in enumerate(GRAD_CASES[(env_name, name)]):
        cstate = make_state(ctrl) if make_state else ()

        def f(p, o):
            return jnp.sum(ctrl.step(o, cstate, key, p)[0] ** 2)

        g_params, g_obs = jax.grad(f, argnums=(0, 1))(params, obs)
        for leaf in jax.tree_util.tree_leaves((g_params, g_obs)):
            assert np.all(np.isfinite(leaf))
        assert any(np.any(np.abs(l) > 0) for l in jax.tree_util.tree_leaves(g_obs))
        if i == 0:  # far from every phase boundary the sigmoid gates equal the hard switches
            np.testing.assert_allclose(ctrl.step(obs, cstate, key)[0], hard.step(obs, cstate, key)[0], atol=2e-3)


@pytest.mark.parametrize("env_name, name", list(GRAD_CASES))
def test_controllers_are_finite_with_the_goal_at_the_object(env_name, name):
    # HER's "future" goals are achieved goals: before the object moves, the goal is exactly
    # where the object is (and where a slide controller latched it). What evaluates the
    # controller on replayed observations meets it there (joint training, algo.train_controller,
    # does); it must stay finite.
    key = jax.random.PRNGKey(0)
    for ctrl in (envs.make_controller(env_name, name), envs.make_controller(env_name, name).with_differentiable()):
        for obs, make_state in GRAD_CASES[(env_name, name)]:
            cstate = make_state(ctrl) if make_state else ()
            at = cstate["puck0"] if isinstance(cstate, dict) and "puck0" in cstate and cstate["latched"] > 0 \
                else obs["achieved_goal"]
            o = dict(obs, desired_goal=jnp.asarray(at))
            action = ctrl.step(o, cstate, key)[0]
            assert np.all(np.isfinite(np.asarray(action))), (name, np.asarray(action))
            grad = jax.grad(lambda oo: jnp.sum(ctrl.step(oo, cstate, key)[0] ** 2))(o)
            assert all(np.all(np.isfinite(np.asarray(g))) for g in jax.tree_util.tree_leaves(grad)), name


def test_slap_strike_follows_the_trapezoid_profile():
    """Appendix B.1: per-step displacement (v_{t-1} + v_t)/2 dt, v_t = a t dt, a = v^2/(2 disp)."""
    ctrl = envs.make_controller("FetchSlide", "slap")
    p = ctrl.params
    d = np.linalg.norm(np.subtract(GOAL[:2], PUCK[:2]))
    v = np.sqrt(2 * p["mu"] * 9.81 * d) / p["impact_ratio"]
    a = v**2 / (2 * p["disp"])
    for t in (1.0, 2.0):
        armed_state = _slide_state(ctrl, PUCK, 1.0, t - 1.0)
        action, new_state = ctrl.step(_slide_obs([1.2, 0.74, 0.412], PUCK, GOAL), armed_state, jax.random.PRNGKey(0))
        expected = 0.5 * (min(a * (t - 1) * 0.04, v) + min(a * t * 0.04, v)) * 0.04
        assert float(jnp.linalg.norm(action[:2])) * 0.05 == pytest.approx(expected, rel=1e-4)
        assert float(new_state["t"]) == t
