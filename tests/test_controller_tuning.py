"""Controller parameters: ranges and validation, gradients, joint training, simulator tuning."""

import dataclasses
import json
import os
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from envs.pusher import spec as pusher_spec
from envs.pusher.controllers import baseline_torque, feedback_torque
from rpl_jax import config
from rpl_jax.commands import main as cli
from rpl_jax.controller_params import check_params, initial_phi, project, with_params
from rpl_jax.testing import joint_probe
from rpl_jax.controller_tuning import (compare, finite_difference, reflect, smoothed_estimator,
                                      smoothed_value_and_grad_fn, tune,
                                      value_and_grad_fn)
from rpl_jax.testing.reference import one_run

ALL = [(e, c) for e in envs.names() for c in envs.controller_names(e)]


def _f32(*values):
    return jnp.asarray(values, jnp.float32)


# One obs per task family, inside each controller's smooth operating region (no saturation).
OBS = {
    "FetchReach": {"observation": jnp.concatenate([_f32(1.30, 0.70, 0.50), jnp.zeros(7)]),
                   "achieved_goal": _f32(1.30, 0.70, 0.50), "desired_goal": _f32(1.32, 0.71, 0.51)},
    # Gripper behind the object on the push line, low: the push phase.
    "FetchPush": {"observation": jnp.concatenate([_f32(1.25, 0.75, 0.425, 1.30, 0.75, 0.425), jnp.zeros(19)]),
                  "achieved_goal": _f32(1.30, 0.75, 0.425), "desired_goal": _f32(1.36, 0.76, 0.425)},
    "ScrewCap": {"observation": _f32(0, 0, 0, 0, 0, 0, 2.0, 1.0), "achieved_goal": _f32(0.0095),
                 "desired_goal": _f32(0.01)},
    "PusherPolicy1": {"observation": jnp.zeros(pusher_spec.OBS_SIZE).at[pusher_spec.Q].set(_f32(0.6, -1.2, 0.5))
                      .at[pusher_spec.PHASE].set(0.3), "achieved_goal": _f32(-0.1, 0.5, 0.0),
                      "desired_goal": _f32(0.1, 0.6, 0.3)},
}
SMOOTH = [("FetchReach", "p", "FetchReach"), ("FetchPush", "imperfect", "FetchPush"),
          ("ScrewCap", "pd", "ScrewCap"), ("ScrewCapTighten", "pd", "ScrewCap"),
          ("ScrewCap", "constant", "ScrewCap"), ("PusherPolicy1", "baseline", "PusherPolicy1"),
          ("PusherPolicy1", "feedback", "PusherPolicy1")]


@pytest.mark.parametrize("env_name,name", ALL)
def test_ranges_name_scalar_params_and_contain_the_defaults(env_name, name):
    ctrl = envs.make_controller(env_name, name)
    for k, (low, high) in ctrl.ranges.items():
        assert jnp.ndim(ctrl.params[k]) == 0 and low < high, k
        assert low <= float(ctrl.params[k]) <= high, (k, ctrl.params[k], (low, high))
    assert check_params(ctrl, {k: float(ctrl.params[k]) for k in ctrl.ranges}) == {
        k: float(ctrl.params[k]) for k in ctrl.ranges}


def test_a_float32_bound_read_back_is_in_range():
    # Learned and tuned phi are float32: a parameter projected onto its bound 0.02 is exported
    # (params.npz, `tune --out`) as 0.019999999552965164. Feeding it back must work and give
    # the bound; a value truly outside still fails.
    ctrl = envs.make_controller("FetchPush", "imperfect")
    low = ctrl.ranges["approach_height"][0]
    read_back = float(np.float32(low))
    assert read_back < low
    assert check_params(ctrl, {"approach_height": read_back}) == {"approach_height": low}
    with pytest.raises(ValueError, match="outside its range"):
        check_params(ctrl, {"approach_height": low * (1 - 1e-4)})


def test_params_validation_lists_every_problem():
    ctrl = envs.make_controller("FetchPush", "imperfect")
    with pytest.raises(ValueError) as e:
        check_params(ctrl, {"push_gian": 1.0, "standoff": 0.5, "move_gain": "fast", "align_tol": 0.01})
    text = str(e.value)
    assert text.startswith("3 controller parameter error(s)")
    assert "'push_gian'" in text and "did you mean 'push_gain'" in text
    assert "standoff: 0.5 is outside its range [0.02, 0.1]" in text and "move_gain: expected a finite number" in text
    tuned = with_params(ctrl, {"push_gain": 0.8})
    assert tuned.params["push_gain"] == 0.8 and ctrl.params["push_gain"] == 0.5
    clipped = project({"push_gain": jnp.float32(5.0), "standoff": jnp.float32(0.0)}, ctrl.ranges)
    assert float(clipped["push_gain"]) == 2.0 and float(clipped["standoff"]) == pytest.approx(0.02)


def test_config_checks_controller_params_before_compiling():
    raw = {"env": {"name": "FetchPush", "controller": "imperfect", "controller_params": {"push_gian": 1.0,
                                                                                         "standoff": 1.0}},
           "algo": {"residual": True, "controller_lr": -1.0}}
    with pytest.raises(ValueError) as e:
        config.from_dict(raw)
    text = str(e.value)
    assert text.startswith("3 config error(s)") and "algo.controller_lr: must be >= 0" in text
    assert "env.controller_params: unknown parameter 'push_gian'" in text and "env.controller_params: standoff" in text
    with pytest.raises(ValueError, match="algo.train_controller: true needs algo.residual"):
        config.from_dict({"algo": {"train_controller": True}})
    cfg = config.from_dict({"env": {"name": "FetchPush", "controller": "imperfect",
                                    "controller_params": {"push_gain": 0.8}}, "algo": {"residual": True}})
    assert cfg.env.controller_params == {"push_gain": 0.8}


@pytest.mark.parametrize("env_name,name,obs_key", SMOOTH)
def test_controller_gradients_are_finite_and_match_finite_differences(env_name, name, obs_key):
    ctrl = envs.make_controller(env_name, name).with_differentiable(True)
    if env_name == "PusherPolicy1":  # the pre-saturation torque: this arbitrary pose saturates the action
        ctrl = dataclasses.replace(ctrl, fn={"baseline": baseline_torque, "feedback": feedback_torque}[name])
    obs = OBS[obs_key]
    weights = jax.random.normal(jax.random.key(1), jnp.shape(ctrl(obs)))

    def objective(phi):
        return jnp.sum(weights * ctrl(obs, {**ctrl.params, **phi}))

    with jax.enable_x64(True):  # float64 central differences
        phi = {k: jnp.asarray(float(v), jnp.float64) for k, v in initial_phi(ctrl).items()}
        grads = jax.grad(objective)(phi)
        assert all(np.isfinite(float(g)) for g in grads.values())
        fd = finite_difference(jax.jit(lambda p, _: objective(p)), phi, None, 1e-5, ctrl.ranges, sorted(phi))
    assert any(abs(float(g)) > 1e-6 for g in grads.values())  # some parameter acts here
    for k in phi:
        np.testing.assert_allclose(float(grads[k]), fd[k], rtol=1e-3, atol=1e-6, err_msg=k)


def test_the_unguarded_recipe_is_the_classic_path_bit_for_bit():
    """With joint training off and the residual recipe's gate and guard switched off (the actor
    from epoch 0, a full-range residual), training is the classic RPL path of commit e7d035e:
    the same parameter bits and the same values of every metric that path had (the recipe's own
    metrics come on top; the loss-settling burn-in's ``burn_in_delta`` is gone)."""
    with open(os.path.join(os.path.dirname(__file__), "classic_rpl_reference.json")) as f:
        reference = json.load(f)
    recorded = reference.pop("jax_version")
    if jax.__version__ != recorded:
        pytest.skip(f"the bitwise reference was recorded with jax {recorded}; this is jax {jax.__version__}")
    for m in reference["metrics"]:
        m.pop("burn_in_delta")
    ts, history = joint_probe.run()
    assert ts.algo.controller == ()
    got = joint_probe.fingerprint((ts, history))
    got["metrics"] = [{k: m[k] for k in r} for m, r in zip(got["metrics"], reference["metrics"])]
    if json.dumps(got) == json.dumps(reference):
        return  # bit for bit: the CPU the reference was recorded on, or one that rounds alike
    # Another CPU's XLA rounds the same program differently (a 2-core AMD EPYC: 1-ulp metric
    # differences, other params bits, the recording code included), so elsewhere it is to float
    # rounding.
    for epoch, (g, r) in enumerate(zip(got["metrics"], reference["metrics"])):
        for k in r:
            np.testing.assert_allclose(g[k], r[k], rtol=1e-5, atol=1e-7, equal_nan=True, err_msg=f"epoch {epoch} {k}")


def test_joint_training_moves_the_controller_and_keeps_it_in_range():
    low, high = 0.1, 0.35
    ctrl = joint_probe.toy_controller(ranges={"gain": (low, high)})
    ts, history = joint_probe.run(["algo.train_controller=true", "algo.controller_lr=0.01"], controller=ctrl,
                                  epochs=4)
    gain = float(ts.algo.controller.phi["gain"])
    assert joint_probe.GAIN + 0.05 < gain <= high
    assert all(np.isfinite(m["controller_loss"]) for m in history)
    with pytest.raises(ValueError, match="needs a stateless controller with tunable"):
        joint_probe.run(["algo.train_controller=true"])  # the toy controller without ranges


def test_td3_moves_the_controller_only_with_the_delayed_actor():
    from rpl_jax.testing.probe_envs import PointGoal
    from rpl_jax.testing.reference import collect
    from rpl_jax.testing.tiny import actor_on
    from rpl_jax.train import make_train, update

    cfg = config.load(None, joint_probe.SMALL + ["algo.name=td3", "algo.td3.policy_delay=2", "algo.train_controller=true",
                                                 "algo.controller_lr=0.01"], check_env=False)
    trainer = one_run(make_train(cfg, PointGoal(), joint_probe.tunable_toy_controller()))
    setup = trainer.setup
    ts = jax.jit(lambda ts, k: collect(setup, ts, k)[0])(actor_on(trainer.init(jax.random.key(0))), jax.random.key(2))
    step = jax.jit(lambda ts, k: update(setup, ts, k)[0])
    changed = lambda a, b: any(bool(jnp.any(x != y)) for x, y in zip(jax.tree_util.tree_leaves(a),  # noqa: E731
                                                                       jax.tree_util.tree_leaves(b)))
    moved = []
    for k in jax.random.split(jax.random.key(1), 4):
        algo = step(ts, k)
        moved.append((changed(algo.actor, ts.algo.actor), changed(algo.controller.phi, ts.algo.controller.phi)))
        ts = ts.replace(algo=algo)
    assert moved == [(True, True), (False, False), (True, True), (False, False)]


@pytest.fixture(scope="module")
def reach():
    env, ctrl = envs.make_with_controller("FetchReach", "p")
    ctrl = with_params(ctrl, {"gain": 0.2})
    return ctrl, value_and_grad_fn(env, ctrl, steps=6)


def test_reach_simulator_gradient_matches_finite_differences(reach):
    ctrl, grad_fn = reach
    keys = jax.random.split(jax.random.key(0), 4)
    phi = initial_phi(ctrl)
    value, grads = grad_fn(phi, keys)
    fd = finite_difference(lambda p, k: grad_fn(p, k)[0], phi, keys, 0.01, ctrl.ranges, ["gain"])
    result = compare(grads, fd)
    assert float(grads["gain"]) < 0  # a larger gain gets closer in 6 steps
    assert result["per_parameter"]["gain"]["rel_error"] < 0.02, result


def test_tuning_lowers_the_reach_loss(reach):
    ctrl, grad_fn = reach
    phi, history = tune(grad_fn, ctrl, episodes=4, iters=4, lr=0.1, key=jax.random.key(1))
    assert ctrl.ranges["gain"][0] <= phi["gain"] <= ctrl.ranges["gain"][1] and phi["gain"] > 0.4
    keys = jax.random.split(jax.random.key(7), 4)
    before = float(grad_fn(initial_phi(ctrl), keys)[0])
    after = float(grad_fn({"gain": jnp.float32(phi["gain"])}, keys)[0])
    assert after < 0.8 * before, (before, after, history)


def test_smoothed_estimate_matches_the_smooth_gradient(reach):
    # On the smooth reach loss the Gaussian-smoothed gradient at a small sigma is the analytic
    # one times mean(u^2) over the pairs (~1 +- 0.18 at 64 pairs): a wrong scale (range, the 2
    # of the central difference) or sign falls outside [0.6, 1.6]. Then it tunes like the
    # analytic gradient does.
    ctrl, grad_fn = reach
    env = envs.make("FetchReach")
    smoothed = smoothed_value_and_grad_fn(env, ctrl, 6, ["gain"], sigma=0.01, pairs=64)
    keys = jax.random.split(jax.random.key(0), 4)
    phi = initial_phi(ctrl)
    value, grads = grad_fn(phi, keys)
    s_value, s_grads = smoothed(phi, keys)
    assert abs(float(s_value) - float(value)) < 1e-3 * float(value) + 1e-6  # the gates do not bind here
    ratio = float(s_grads["gain"]) / float(grads["gain"])
    assert 0.6 < ratio < 1.6, (s_grads, grads)
    phi_t, history = tune(smoothed, ctrl, episodes=4, iters=4, lr=0.1, key=jax.random.key(1))
    assert phi_t["gain"] > 0.4 and history[-1] < history[0], (phi_t, history)


def test_a_parameter_on_its_bound_adds_no_noise_to_the_others_estimates():
    # L depends on "a" only. Inside the range b's estimate is 3 mean(u_a u_b): the cross-term
    # noise of any zeroth-order estimate. With "a" on its lower bound and clipped perturbations
    # (+u moves "a" inward, -u leaves it on the bound, or the reverse) half of that noise stayed,
    # 1.5 mean(u_a u_b) (~0.5 at 8 pairs), though a pinned parameter cannot move; mirrored
    # perturbations give equal losses on both sides of every pair, so it is 0 (to rounding).
    ranges = {"a": (0.0, 1.0), "b": (0.0, 1.0)}
    est = smoothed_estimator(lambda phi, keys: 3.0 * phi["a"], ranges, sigma=0.2, pairs=8)
    for seed in range(3):
        _, g = est({"a": jnp.float32(0.0), "b": jnp.float32(0.5)}, jax.random.split(jax.random.key(seed), 2))
        assert abs(float(g["b"])) < 1e-6, g
    # Inside the range it estimates the slope: 3 for a, 0 for b (+- 3 / sqrt(pairs) each).
    many = smoothed_estimator(lambda phi, keys: 3.0 * phi["a"], ranges, sigma=0.05, pairs=512)
    _, g = many({"a": jnp.float32(0.5), "b": jnp.float32(0.5)}, jax.random.split(jax.random.key(0), 2))
    assert abs(float(g["a"]) - 3.0) < 0.6 and abs(float(g["b"])) < 0.6, g
    np.testing.assert_allclose(np.asarray(reflect(jnp.array([-0.2, 0.3, 1.1, 2.5]), 0.0, 1.0)), [0.2, 0.3, 0.9, 0.0],
                               atol=1e-6)


def test_smoothed_estimator_rejects_bad_settings(capsys):
    env, ctrl = envs.make_with_controller("FetchReach", "p")
    with pytest.raises(ValueError, match="sigma must be in"):
        smoothed_value_and_grad_fn(env, ctrl, 6, sigma=0.8)
    with pytest.raises(ValueError, match="pairs must be an integer >= 1"):
        smoothed_value_and_grad_fn(env, ctrl, 6, pairs=0)
    assert cli.main(["tune", "--env", "FetchReach", "--controller", "p", "--estimator", "smoothed",
                     "--sigma", "0.7"]) == 2
    assert "--sigma must be at most 0.5" in capsys.readouterr().err
    assert cli.main(["tune", "--env", "FetchReach", "--controller", "p", "--pairs", "8"]) == 2
    assert "add --estimator smoothed" in capsys.readouterr().err


def test_tune_cli_rejects_unknown_parameters(capsys):
    assert cli.main(["tune", "--env", "FetchReach", "--controller", "p", "--params", "gian"]) == 2
    assert "did you mean 'gain'" in capsys.readouterr().err


def test_rollout_params_override_the_controller(tmp_path, capsys):
    # A p-controller at gain 0.05 closes 5% of the distance per step instead of all of it: it
    # spends many more steps outside the goal and ends farther from it. The same value from a
    # file (as `tune --out` writes it) gives the same episodes.
    base = ["rollout", "--env", "FetchReach", "--controller", "p", "--episodes", "16", "--num-envs", "16", "--json"]
    assert cli.main(base) == 0
    default = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert cli.main(base + ["--params", "{gain: 0.05}"]) == 0
    slow = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert slow["return"] < default["return"] - 10 and slow["final_distance"] > 10 * default["final_distance"], (
        slow, default)
    path = tmp_path / "tuned.yaml"
    path.write_text("gain: 0.05\n")
    assert cli.main(base + ["--params", str(path)]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["final_distance"] == slow["final_distance"]
    assert cli.main(base + ["--params", "{gain: 7.0}"]) == 2
    assert "gain: 7.0 is outside its range [0.05, 2.0]" in capsys.readouterr().err


@pytest.mark.parametrize("ranges,params,match", [
    ({"gain": (0.5, 0.5)}, {"gain": 0.5}, "low < high"),
    ({"gain": (0.0, float("inf"))}, {"gain": 0.5}, "low < high"),
    ({"gain": (0.0, 1.0)}, {"gain": 2.0}, "outside its range"),
    ({"gian": (0.0, 1.0)}, {"gain": 0.5}, "not a top-level entry"),
    ({"gain": 1.0}, {"gain": 0.5}, "not a pair"),
])
def test_a_controller_with_a_bad_range_is_refused_when_built(ranges, params, match):
    # A zero-width range would make the unit coordinates the optimisers step in divide by 0.
    from envs.controller import Controller

    with pytest.raises(ValueError, match=match):
        Controller(name="toy", fn=lambda obs, p, d: obs, params=params, ranges=ranges)


def test_tune_reports_success_before_and_after_the_bounds_reached_and_what_it_wrote(tmp_path, capsys):
    out = tmp_path / "p.yaml"
    assert cli.main(["tune", "--env", "FetchReach", "--controller", "p", "--iters", "2", "--episodes", "2",
                     "--steps", "6", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out.strip().splitlines()[-1])
    assert 0.0 <= summary["success_before"] <= 1.0 and 0.0 <= summary["success_after"] <= 1.0
    assert summary["success_before"] == 1.0  # the p controller alone reaches every goal
    assert "success over 256 episodes" in captured.err and f"wrote {out}" in captured.err
    assert "gain:" in captured.err and out.exists()


def test_a_tuned_value_on_its_bound_is_flagged():
    from rpl_jax.commands.tune import bounds_reached

    ctrl = types.SimpleNamespace(ranges={"a": (0.0, 1.0), "b": (0.1, 0.5), "c": (0.0, 2.0)})
    assert bounds_reached(ctrl, {"a": 0.0, "b": 0.5, "c": 1.0}) == {"a": "lower", "b": "upper"}
