"""Screw-cap tasks: thread equality, breakaway friction, controllers, randomisation, config."""

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import envs

N = 16
FIXED = dict(pitch_range=(0.0006, 0.0006), breakaway_torque_range=(0.8, 0.8),
             static_friction_range=(0.2, 0.2), dynamic_friction_range=(0.1, 0.1),
             inertia_range=(0.001, 0.001))
TILTED = dict(axis=(1.0, 0.0, 1.0), axis_tilt_range=(0.2, 0.6))


def episode(env, policy, n, key):
    """One episode in ``n`` envs without auto-reset; ``policy(obs, t) -> [n, 1]``."""

    def run(key):
        s0 = jax.vmap(env.reset)(jax.random.split(key, n))

        def body(s, t):
            a = policy(s.obs, t)
            s2 = jax.vmap(env.step)(s, a)
            cap = s2.data.xpos[:, env._cap]
            return s2, dict(action=a, obs=s2.obs, metrics=s2.metrics, reward=s2.reward, qpos=s2.data.qpos, cap=cap)

        _, traj = jax.lax.scan(body, s0, jnp.arange(env.episode_length))
        return s0, traj

    return jax.device_get(jax.jit(run)(key))


def thread_error(env, s0, traj):
    """Max over the episode of |q_slide - pitch * q_hinge| (m)."""
    pitch = s0.info["params"]["pitch"]
    q = traj["qpos"]
    return np.abs(q[..., env._slide_q] - pitch * q[..., env._hinge_q]).max()


# One compiled episode per task config: the first half of the envs runs "pd", the rest "constant".
HALF = {"pd": slice(0, N // 2), "constant": slice(N // 2, N)}
_CACHE = {}


def controllers_episode(env_name, **overrides):
    k = (env_name, tuple(sorted(overrides.items())))
    if k not in _CACHE:
        env = envs.make(env_name, **overrides)
        pd, const = (envs.make_controller(env_name, c) for c in ("pd", "constant"))
        first = (jnp.arange(N) < N // 2)[:, None]
        policy = lambda obs, t: jnp.where(first, jax.vmap(pd)(obs), jax.vmap(const)(obs))
        _CACHE[k] = (env,) + episode(env, policy, N, jax.random.PRNGKey(7))
    return _CACHE[k]


@pytest.mark.parametrize("env_name, overrides", [("ScrewCap", TILTED), ("ScrewCapTighten", {})])
@pytest.mark.parametrize("controller, band", [("pd", (0.95, 1.0)), ("constant", (0.95, 1.0))])
def test_controller_succeeds_in_band_and_thread_holds(env_name, overrides, controller, band):
    env, s0, traj = controllers_episode(env_name, **overrides)
    rate = float(np.mean(traj["metrics"]["is_success"][-1, HALF[controller]]))
    assert band[0] <= rate <= band[1], rate
    assert thread_error(env, s0, traj) < 1e-4
    # The cap moved in the task's direction along h: out when unscrewing, in when screwing.
    h = traj["obs"]["observation"][-1, :, 0:3]
    rise = np.sum((traj["cap"][-1] - s0.data.xpos[:, env._cap]) * h, axis=-1)
    assert np.all(np.sign(rise) == env.cfg.direction)
    # mean_abs_torque is the episode's mean |tau_z| in N m.
    expected = env.cfg.tau_max * np.mean(np.abs(traj["action"][..., 0]), axis=0)
    np.testing.assert_allclose(traj["metrics"]["mean_abs_torque"][-1], expected, rtol=1e-5)


def test_thread_holds_when_the_torque_jumps():
    """Random bang-bang torques (held for random spans) over the randomised range, tilted axes.

    The smooth laws above never stop the cap abruptly. At 8 line-search iterations a cap cut
    from full torque to 0 slid free of its hinge by up to centimetres (the goal is ~4 mm), on
    nearly every episode of this kind.
    """
    env = envs.make("ScrewCap", **TILTED)
    levels = jnp.array([-1.0, 0.0, 0.3, 1.0])
    k1, k2 = jax.random.split(jax.random.PRNGKey(3))
    draws = levels[jax.random.randint(k1, (env.episode_length, N), 0, 4)]
    hold = jax.random.bernoulli(k2, 0.6, (env.episode_length, N))
    _, actions = jax.lax.scan(lambda prev, x: (jnp.where(x[1], prev, x[0]),) * 2, draws[0], (draws, hold))
    s0, traj = episode(env, lambda obs, t: actions[t][:, None], N, jax.random.PRNGKey(4))
    assert np.mean(np.abs(np.diff(traj["action"][..., 0], axis=0)) >= 1.0) > 0.1  # the jumps happened
    assert thread_error(env, s0, traj) < 1e-4
    # The task's own thread_error metric is the running max of the same quantity.
    q, pitch = traj["qpos"], s0.info["params"]["pitch"]
    running = np.maximum.accumulate(np.abs(q[..., env._slide_q] - pitch * q[..., env._hinge_q]), axis=0)
    np.testing.assert_allclose(traj["metrics"]["thread_error"], running, rtol=1e-5, atol=1e-9)


def test_mjx_agrees_with_converged_c_mujoco():
    """One episode of jumps (break free, full torque, cut, reverse, creep, cut) against C MuJoCo.

    The C replica sets the hinge friction before every substep by the task's law, written out
    here again. C's line search needs 50 iterations on these stops (at the task's 4 / 16 the C
    thread breaks by 1 cm), so C runs converged: 50 Newton and 50 line-search iterations.
    """
    env = envs.make("ScrewCap", **FIXED)
    pitch, inertia, brk, sta, dyn = 0.0006, 0.001, 0.8, 0.2, 0.1
    torque = np.array([0.5] * 3 + [1.0] * 12 + [0.0] * 4 + [-1.0] * 6 + [0.3] * 5 + [1.0] * 8 + [0.0] * 12,
                      np.float32)
    assert len(torque) == env.episode_length

    def run(key):
        body = lambda s, a: (lambda s2: (s2, (s2.data.qpos, s2.data.qvel)))(env.step(s, a[None]))
        return jax.lax.scan(body, env.reset(key), jnp.asarray(torque))[1]

    qpos, qvel = jax.device_get(jax.jit(run)(jax.random.PRNGKey(0)))
    m = env.mj_model
    m.opt.iterations, m.opt.ls_iterations = 50, 50
    m.eq_data[env._thread, 1] = pitch
    m.body_inertia[env._cap] = env._inertia_shape * inertia
    m.dof_invweight0[env._hinge_v] = 1.0 / inertia
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    broken, c_qpos, c_qvel = False, [], []
    for a in torque:
        d.ctrl[0] = env.cfg.tau_max * float(a)
        broken = broken or abs(d.ctrl[0]) > brk
        for _ in range(env.cfg.n_substeps):
            stuck = abs(d.qvel[env._hinge_v]) < env.cfg.stick_velocity
            m.dof_frictionloss[env._hinge_v] = (sta if stuck else dyn) if broken else brk
            mujoco.mj_step(m, d)
        c_qpos.append(d.qpos.copy())
        c_qvel.append(d.qvel.copy())
    c_qpos, c_qvel = np.array(c_qpos), np.array(c_qvel)
    assert np.ptp(c_qpos[:, env._hinge_q]) > 3.0  # it turned both ways, a turn's half and more
    np.testing.assert_allclose(qpos[:, env._hinge_q], c_qpos[:, env._hinge_q], atol=2e-3)
    np.testing.assert_allclose(qpos[:, env._slide_q], c_qpos[:, env._slide_q], atol=2e-5)
    np.testing.assert_allclose(qvel[:, env._hinge_v], c_qvel[:, env._hinge_v], atol=5e-3)


def test_reward_is_named_terms_and_goal_part_matches_compute_reward():
    env, s0, traj = controllers_episode("ScrewCap", **TILTED)
    m = traj["metrics"]
    np.testing.assert_allclose(traj["reward"], m["reward_success"] + m["reward_progress"] + m["reward_torque"], atol=1e-6)
    goal_part = env.compute_reward(traj["obs"]["achieved_goal"], traj["obs"]["desired_goal"])
    np.testing.assert_allclose(traj["reward"] - m["reward_torque"], goal_part, atol=1e-6)
    np.testing.assert_allclose(m["reward_torque"], -env.cfg.torque_penalty * np.abs(traj["action"][..., 0]), rtol=1e-6)
    # The progress reward rises to its cap (a share of the success bonus) as the cap turns.
    assert m["reward_progress"][0].max() < m["reward_progress"][-1].min() == pytest.approx(0.2)


def test_success_paid_once_sums_to_the_bonus_and_blocks_her():
    """success_reward "once": the bonus at the first success step only, progress as increments
    of the best progress; same physics as every-step payment (the reward does not act)."""
    env, s0, traj = controllers_episode("ScrewCap", success_reward="once", success_bonus=3.0, **TILTED)
    _, _, every = controllers_episode("ScrewCap", **TILTED)
    m = traj["metrics"]
    np.testing.assert_allclose(traj["obs"]["achieved_goal"], every["obs"]["achieved_goal"], atol=1e-7)
    np.testing.assert_allclose(traj["reward"], m["reward_success"] + m["reward_progress"] + m["reward_torque"], atol=1e-6)
    success = m["is_success"]  # [T, N]
    assert success[-1].all()  # both laws succeed here (test above): the bonus is due once per env
    first = np.argmax(success > 0, axis=0)
    paid = m["reward_success"]
    np.testing.assert_allclose(paid[first, np.arange(N)], 3.0)
    np.testing.assert_allclose(paid.sum(0), 3.0, rtol=1e-6)  # nothing at any other step
    np.testing.assert_allclose(m["reward_progress"].sum(0), 0.2 * 3.0 * m["progress"].max(0), rtol=1e-5)
    assert (m["reward_progress"] >= 0).all()
    assert not env.relabelable and envs.make("ScrewCap").relabelable

    from rpl_jax import config, train
    cfg = config.load("configs/screw/rpl_td3.yaml", ["env.overrides.success_reward=once", "train.her.strategy=future"])
    with pytest.raises(ValueError, match="her.strategy='future'.*history"):
        train.make_setup(cfg, env, envs.make_controller("ScrewCap", "pd"))


def test_terminating_on_success_is_not_relabelable():
    """HER recomputes rewards, not ``terminated``: a relabelled transition would stay terminal
    at the original goal's success, a goal it may never have reached, so HER is refused."""
    from rpl_jax import config, train
    env = envs.make("ScrewCap", terminate_on_success=True)
    assert not env.relabelable
    cfg = config.load("configs/screw/rpl_td3.yaml", ["env.overrides.terminate_on_success=true",
                                                     "train.her.strategy=future"])
    with pytest.raises(ValueError, match="her.strategy='future'.*end at the goal"):
        train.make_setup(cfg, env, envs.make_controller("ScrewCap", "pd"))


def test_randomised_axis_is_unit_and_cap_rises_along_it():
    env, s0, traj = controllers_episode("ScrewCap", **TILTED)
    h = traj["obs"]["observation"][-1, :, 0:3]
    np.testing.assert_allclose(np.linalg.norm(h, axis=-1), 1.0, atol=1e-5)
    nominal = np.array([1.0, 0.0, 1.0]) / math.sqrt(2)
    tilt = np.arccos(np.clip(h @ nominal, -1, 1))
    assert np.all((tilt > 0.2 - 1e-3) & (tilt < 0.6 + 1e-3)), tilt
    assert np.ptp(h, axis=0).max() > 0.1  # axes differ between episodes
    move = traj["cap"][-1] - s0.data.xpos[:, env._cap]
    along = np.sum(move * h, axis=-1)
    assert np.all(along > 0)
    np.testing.assert_allclose(move, along[:, None] * h, atol=1e-6)


def test_breakaway_static_and_dynamic_friction():
    """Breakaway 0.8 N m, static 0.2, dynamic 0.1, tau_max 1.5; one env per torque schedule."""
    env = envs.make("ScrewCap", **FIXED)
    T = env.episode_length
    schedule = np.zeros((T, 4), np.float32)
    schedule[:, 0] = 0.7          # below breakaway throughout
    schedule[:, 1] = 0.9          # above breakaway throughout
    schedule[0, 2], schedule[1:, 2] = 0.9, 0.15   # break, then between dynamic and static
    schedule[0, 3], schedule[1:20, 3], schedule[20:, 3] = 0.9, 0.0, 0.15  # break, stop, then 0.15
    actions = jnp.asarray(schedule / env.cfg.tau_max)[..., None]
    s0, traj = episode(env, lambda obs, t: actions[t], 4, jax.random.PRNGKey(0))
    theta = traj["qpos"][:, :, env._hinge_q]
    broken = traj["obs"]["observation"][:, :, 7]
    assert abs(theta[-1, 0]) < 0.02 and broken[-1, 0] == 0          # sealed: at most a creep
    assert theta[-1, 1] > 2 * math.pi and broken[0, 1] == 1           # breaks free at once
    # Once moving, 0.15 N m (below static, above dynamic friction) keeps it turning...
    assert theta[-1, 2] - theta[10, 2] > 0.3 * (0.15 - 0.1) / 0.2 * (T - 11) * env.dt
    # ...but does not start a cap at rest.
    assert abs(theta[-1, 3] - theta[19, 3]) < 0.01


def test_randomisation_within_ranges_and_applied_to_the_model():
    env, s0, _ = controllers_episode("ScrewCap", **TILTED)
    p, c = s0.info["params"], env.cfg
    for name, (lo, hi) in (("pitch", c.pitch_range), ("breakaway", c.breakaway_torque_range),
                           ("static", c.static_friction_range), ("dynamic", c.dynamic_friction_range),
                           ("inertia", c.inertia_range)):
        assert np.all((p[name] >= lo) & (p[name] <= hi)), name
        assert np.ptp(p[name]) > 0.5 * (hi - lo), name
    np.testing.assert_allclose(s0.obs["desired_goal"][:, 0], c.turns * 2 * math.pi * p["pitch"], rtol=1e-6)
    model = jax.jit(jax.vmap(env.model_for))(p)
    np.testing.assert_allclose(model.eq_data[:, env._thread, 1], p["pitch"])
    np.testing.assert_allclose(model.body_inertia[:, env._cap, 2], p["inertia"], rtol=1e-6)
    np.testing.assert_allclose(model.body_quat[:, env._bottle], p["quat"])
    # Degenerate ranges stay constants shared by all envs (no per-env model copies).
    fixed = envs.make("ScrewCap", **FIXED)
    assert fixed.model_for(p).eq_data.shape == fixed.mjx_model.eq_data.shape


@pytest.mark.parametrize("controller", ["constant", "pd"])
def test_differentiable_controller_has_finite_gradients(controller):
    ctrl = envs.make_controller("ScrewCap", controller).with_differentiable()
    params = jax.tree_util.tree_map(jnp.float32, ctrl.params)
    obs_list = [  # sealed; broken free mid-way; broken free past the goal
        {"observation": jnp.array([0, 0, 1, 0, 0, 0, 0.0, 0.0]), "achieved_goal": jnp.array([0.0]),
         "desired_goal": jnp.array([0.004])},
        {"observation": jnp.array([0, 0, 1, 0.001, 0.002, 0.002, 3.0, 1.0]), "achieved_goal": jnp.array([0.003]),
         "desired_goal": jnp.array([0.004])},
        {"observation": jnp.array([0, 0, 1, 0.0, 0.0, 0.005, 1.0, 1.0]), "achieved_goal": jnp.array([0.005]),
         "desired_goal": jnp.array([0.004])},
    ]
    hard = envs.make_controller("ScrewCap", controller)
    for obs in obs_list:
        f = lambda p, o: jnp.sum(ctrl(o, p))
        g_params, g_obs = jax.grad(f, argnums=(0, 1))(params, obs)
        for leaf in jax.tree_util.tree_leaves((g_params, g_obs)):
            assert np.all(np.isfinite(leaf))
        assert any(np.any(np.abs(g) > 0) for g in jax.tree_util.tree_leaves(g_params))
        a = ctrl(obs)
        assert a.shape == (1,) and -1 <= float(a[0]) <= 1
        np.testing.assert_allclose(hard(obs), a, atol=0.02)
    if controller == "pd":  # the law reacts to the state
        g_obs = jax.grad(lambda o: jnp.sum(ctrl(o, params)))(obs_list[1])
        assert np.abs(g_obs["achieved_goal"]).max() > 0 and g_obs["observation"][6] < 0


@pytest.mark.parametrize("overrides, names", [
    ({"direction": 0}, "direction"),
    ({"turns": -1.0}, "turns"),
    ({"reward_type": "dens"}, "reward_type"),
    ({"success_reward": "twice"}, "success_reward"),
    ({"success_reward": "once", "reward_type": "sparse"}, "success_reward 'once'"),
    ({"pitch_range": (0.001, 0.0005)}, "pitch_range"),
    ({"dynamic_friction_range": (0.1, 0.3)}, "dynamic_friction_range"),
    ({"breakaway_torque_range": (0.1, 0.2)}, "breakaway_torque_range"),
    ({"tau_max": 0.5}, "tau_max"),
    ({"axis": (0.0, 0.0, 0.0)}, "axis"),
    ({"axis_tilt_range": (0.0, 2.0)}, "axis_tilt_range"),
    ({"inertia_range": (0.0, 0.001)}, "inertia_range"),
    ({"n_substeps": 0, "torque_penalty": -1.0}, "n_substeps.*torque_penalty"),
    ({"pich_range": (0.001, 0.001)}, "did you mean 'pitch_range'"),
])
def test_bad_config_raises_one_clear_error(overrides, names):
    with pytest.raises(ValueError, match=names):
        envs.make("ScrewCap", **overrides)
