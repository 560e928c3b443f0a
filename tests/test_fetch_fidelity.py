"""The Fetch tasks against the real gymnasium-robotics v4 envs' measured behaviour.

The reference figures were measured on FetchReach/Push/Slide/PickAndPlace-v4 (gymnasium-robotics
1.4.2, C MuJoCo 3.3.7) with ``benchmarks/sim_to_sim.py``; docs/fetch_fidelity.md has them.
"""

import importlib.util
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs

# Grip site after a reset, per task (measured on the v4 envs).
REAL_INITIAL_GRIP = {
    "FetchReach": (1.3418, 0.7491, 0.5347),
    "FetchPush": (1.3455, 0.7490, 0.4136),
    "FetchSlide": (0.9927, 0.7490, 0.4127),
    "FetchPickAndPlace": (1.3419, 0.7491, 0.5347),
}
# Realised share of a constant +y command, FetchReach-v4: the first step from rest, then later ones.
REAL_SHARE_FIRST, REAL_SHARE_LATER = 0.6161, 0.6630
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _run(env, actions, state=None, key=0):
    step = jax.jit(env.step)
    state = jax.jit(env.reset)(jax.random.key(key)) if state is None else state
    out = [state]
    for a in actions:
        state = step(state, jnp.asarray(a, jnp.float32))
        out.append(state)
    return out


@pytest.mark.parametrize("name", sorted(REAL_INITIAL_GRIP))
def test_reset_puts_the_gripper_where_the_real_env_does(name):
    env = envs.make(name)
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(1), 8))
    grip = np.asarray(states.obs["observation"][:, 0:3])
    np.testing.assert_allclose(grip, np.broadcast_to(REAL_INITIAL_GRIP[name], grip.shape), atol=1e-3)


@pytest.mark.parametrize("name, z", [("FetchPush", 0.4247), ("FetchSlide", 0.4135), ("FetchPickAndPlace", 0.4247)])
def test_object_and_goal_rest_at_the_real_height(name, z):
    # The real puck rests 6.5 mm deep in the real table; the box 0.3 mm.
    state = jax.jit(envs.make(name).reset)(jax.random.key(0))
    assert float(state.obs["observation"][5]) == pytest.approx(z, abs=1e-3)
    states = _run(envs.make(name), [[0.0, 0.0, 0.0, 0.0]] * 10, state=state)
    assert float(states[-1].obs["observation"][5]) == pytest.approx(z, abs=1e-3)  # and stays there
    if name != "FetchPickAndPlace":  # (half its goals are in the air)
        assert float(state.obs["desired_goal"][2]) == pytest.approx(z, abs=1e-3)


@pytest.mark.parametrize("name", ["FetchPush", "FetchSlide"])
def test_the_table_stops_the_gripper(name):
    # Real v4 envs, grip height after 10 steps from the reset: 0.4195 at zero action (the
    # pressed reset relaxes onto the table), 0.4153 pushing down at full command.
    env = envs.make(name)
    rest = _run(env, [[0.0, 0.0, 0.0, 0.0]] * 10)[-1]
    assert float(rest.obs["observation"][2]) == pytest.approx(0.4195, abs=5e-4)
    pressed = _run(env, [[0.0, 0.0, -1.0, 0.0]] * 10)[-1]
    # Ours presses 3 mm less deep (docs/fetch_fidelity.md); without the pads' contact the
    # gripper would sink to the servo's range (0.35).
    assert 0.4153 - 1e-3 < float(pressed.obs["observation"][2]) < 0.4153 + 4e-3


@pytest.mark.parametrize("name", ["FetchReach", "FetchPickAndPlace"])
def test_gripper_lags_its_command_like_the_real_one(name):
    env = envs.make(name)
    states = _run(env, [[0.0, 1.0, 0.0, 0.0]] * 6)
    y = np.array([float(s.obs["observation"][1]) for s in states])
    share = np.diff(y) / 0.05
    assert share[0] == pytest.approx(REAL_SHARE_FIRST, rel=0.05)
    np.testing.assert_allclose(share[1:], REAL_SHARE_LATER, rtol=0.05)


def test_gripper_holds_still_at_zero_action():
    env = envs.make("FetchReach")
    states = _run(env, [[0.0, 0.0, 0.0, 0.0]] * 10)
    grip = np.array([np.asarray(s.obs["observation"][0:3]) for s in states])
    assert np.abs(grip - grip[0]).max() < 1e-4  # the old servo sank 0.5-0.7 mm a step


@pytest.mark.parametrize("name", ["FetchReach", "FetchPush", "FetchSlide"])
def test_blocked_fingers_read_zero_whatever_the_grip_command(name):
    env = envs.make(name)
    states = _run(env, [[0.3, 0.0, 0.0, 1.0], [0.0, 0.3, 0.0, -1.0], [0.0, 0.0, 0.0, 1.0]])
    o = np.asarray(states[-1].obs["observation"])
    fingers = o[3:5] if name == "FetchReach" else o[9:11]
    finger_vel = o[8:10] if name == "FetchReach" else o[23:25]
    np.testing.assert_array_equal(fingers, 0.0)
    np.testing.assert_array_equal(finger_vel, 0.0)


def test_unblocking_a_scene_without_finger_joints_is_one_clear_error():
    with pytest.raises(ValueError, match="block_gripper=False needs finger joints"):
        envs.make("FetchPush", block_gripper=False)


def test_grip_command_is_relative_zero_holds_the_opening():
    env = envs.make("FetchPickAndPlace")
    states = _run(env, [[0, 0, 0, 1.0]] * 6 + [[0, 0, 0, 0.0]] * 5 + [[0, 0, 0, -1.0]] * 6)
    fingers = np.array([np.asarray(s.obs["observation"][9:11]) for s in states])
    opened, held, closed = fingers[6], fingers[11], fingers[17]
    np.testing.assert_allclose(opened, 0.05, atol=2e-3)  # +1 opens fully (the joint's range)
    np.testing.assert_allclose(held, opened, atol=2e-3)  # 0 holds the opening (was: half open)
    np.testing.assert_allclose(closed, 0.0, atol=2e-3)  # -1 closes fully


def test_fingers_follow_small_commands_as_the_real_ones():
    # From the reset (closed): 4 steps of +0.01, 3 of 0, 3 of -0.005; FetchPickAndPlace-v4's
    # finger opening after each (its fingers are heavy and underdamped: they carry on moving).
    real = [0.00204, 0.00676, 0.01287, 0.01972, 0.02491, 0.02761, 0.02902, 0.02873, 0.02676, 0.02390]
    env = envs.make("FetchPickAndPlace")
    states = _run(env, [[0, 0, 0, g] for g in [0.01] * 4 + [0.0] * 3 + [-0.005] * 3])
    fingers = np.array([np.asarray(s.obs["observation"][9:11]) for s in states[1:]])
    np.testing.assert_allclose(fingers, np.stack([real, real], axis=1), atol=5e-4)


def test_box_pushed_over_the_table_edge_falls():
    env = envs.make("FetchPush")
    state = jax.jit(env.reset)(jax.random.key(0))
    q, edge_x = env._obj_qadr, float(env._table_hi[0])
    data = state.data
    # The box 1 cm inside the far edge, the gripper just behind it, pushing +x.
    qpos = data.qpos.at[q:q + 3].set(jnp.array([edge_x - 0.035, 0.75, 0.425]))
    home = env._grip_home
    qpos = qpos.at[env._grip_qadr].set(jnp.array([edge_x - 0.09, 0.75, 0.425]) - home)
    state = state.replace(data=data.replace(qpos=qpos, ctrl=data.ctrl.at[:3].set(qpos[env._grip_qadr])))
    states = _run(env, [[1.0, 0.0, 0.0, 0.0]] * 4 + [[0.0, 0.0, 0.0, 0.0]] * 20, state=state)
    z = np.array([float(s.obs["observation"][5]) for s in states])
    x = np.array([float(s.obs["observation"][3]) for s in states])
    assert x.max() > edge_x  # it was pushed past the edge
    assert z[-1] < 0.1  # and fell to the floor (a plane under the whole scene held it at 0.425)
    assert z[-1] > -0.01  # where it rests


def test_box_on_the_table_stays_on_it():
    env = envs.make("FetchPush")
    states = _run(env, [[0.0, 0.0, 0.0, 0.0]] * 10)
    np.testing.assert_allclose(float(states[-1].obs["observation"][5]), float(states[0].obs["observation"][5]),
                               atol=1e-3)


# ---- the sim-to-sim harness ------------------------------------------------------------------
def _harness():
    spec = importlib.util.spec_from_file_location("sim_to_sim", os.path.join(ROOT, "benchmarks", "sim_to_sim.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_harness_statistics_from_observations():
    s2s = _harness()
    T, n = 3, 2
    obs = np.zeros((T + 1, n, 25), np.float32)
    obs[:, :, 0:3] = np.array([1.0, 0.7, 0.42])
    obs[1:, 0, 1] += 0.03 * np.arange(1, T + 1)  # env 0's gripper moves 3 cm a step in y
    actions = np.zeros((T, n, 4), np.float32)
    actions[:, 0, 1] = 1.0  # commanded 5 cm a step
    obs[:, :, 3:6] = np.array([1.2, 0.7, 0.425])
    obs[-1, 1, 13] = 0.5  # env 1's object ends yawed by 0.5 rad
    obs[1, 1, 11] = 0.3  # and was tilted by 0.3 rad on the way
    goal = np.broadcast_to(np.array([1.2, 0.72, 0.425], np.float32), (T + 1, n, 3)).copy()
    goal[:, 1, 0] = 1.4
    st = s2s.episode_stats(obs, goal, actions, True, "FetchPush")
    assert st["success"] == 0.5
    assert st["grip_step_ratio"] == pytest.approx(0.6)
    assert st["final_abs_yaw"] == pytest.approx(0.25)
    assert st["tilted_share"] == 0.5
    assert st["max_tilt"] == pytest.approx(0.15, abs=1e-6)


def test_harness_controller_params_are_applied_and_checked():
    s2s = _harness()

    def policy(params):
        args = s2s.argparse.Namespace(policy=None, probe=False, task="FetchPush", controller="imperfect", params=params)
        return s2s.make_policy(args)[1:]

    # Behind the box on the goal line, low: the push phase, a displacement of push_gain x 5 cm.
    o = np.zeros(25, np.float32)
    o[0:3], o[3:6] = (1.26, 0.75, 0.425), (1.30, 0.75, 0.425)
    obs = {"observation": jnp.asarray(o), "achieved_goal": jnp.asarray(o[3:6]),
           "desired_goal": jnp.asarray([1.35, 0.75, 0.425], jnp.float32)}
    (fn, c0), (fn_half, c0_half) = policy(None), policy("{push_gain: 0.25}")
    dx = float(fn(obs, c0, jax.random.key(0))[0][0])
    dx_half = float(fn_half(obs, c0_half, jax.random.key(0))[0][0])
    assert dx == pytest.approx(0.5, abs=0.02) and dx_half == pytest.approx(0.25, abs=0.02)
    with pytest.raises(SystemExit):  # --params without a controller: one argparse error
        s2s.main(["--task", "FetchPush", "--probe", "--params", "{push_gain: 0.25}"])
    with pytest.raises(ValueError, match="no_such_gain"):
        policy("{no_such_gain: 1.0}")


def _reference_python():
    py = os.environ.get("RPL_JAX_SIM2SIM_PYTHON", os.path.join(ROOT, ".sim2sim", "bin", "python"))
    if not os.path.exists(py):
        return None
    ok = subprocess.run([py, "-c", "import gymnasium_robotics"], capture_output=True).returncode == 0
    return py if ok else None


@pytest.mark.skipif(_reference_python() is None,
                    reason="no reference environment (benchmarks/sim_to_sim_venv.sh, or RPL_JAX_SIM2SIM_PYTHON)")
def test_harness_runs_both_sides(tmp_path):
    out = tmp_path / "probe.json"
    subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", "sim_to_sim.py"), "--task", "FetchReach",
                    "--controller", "p", "--episodes", "8", "--real-episodes", "4", "--real-batch", "4",
                    "--real-python", _reference_python(), "--json", str(out)], check=True, capture_output=True)
    import json

    r = json.loads(out.read_text())
    assert r["ours"]["episodes"] == 8 and r["real"]["episodes"] == 4
    assert r["real"]["success"] == 1.0 and r["ours"]["success"] == 1.0
    np.testing.assert_allclose(r["ours"]["initial_grip"], r["real"]["initial_grip"], atol=1e-3)
