"""One rollout program per epoch: the training cycles and the evaluation share one traced rollout.

The epoch (rpl_jax.train.train_epoch) scans ``cycles_per_epoch + eval_chunks`` phases of one
rollout of the ``num_envs`` training envs; the evaluation phases act deterministically and
neither store nor update. Checked here: the lowered epoch calls the env's physics from one
place; the evaluation metrics equal a separate ``evaluate`` (the first ``train.eval.envs`` envs,
same key and parameters); the training equals the cycles run one by one (same keys); every
cycle inserts exactly ``num_envs`` episodes; train.eval.every's NaN pattern; a stateful, random
controller.
"""

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.controller import Controller
from rpl_jax import config, train
from rpl_jax.rollout import episode_values, evaluate, rollout
from rpl_jax.testing import reference
from rpl_jax.testing.probe_envs import PointGoal
from rpl_jax.testing.reference import one_run

N, C = 8, 3
SMALL = ["algo.hidden=16", "algo.depth=1", "algo.batch_size=32", "algo.target_update=step", "algo.action_l2=0.05",
         f"train.num_envs={N}", f"train.cycles_per_epoch={C}", "train.updates_per_cycle=5", "train.buffer_size=400",
         "train.epochs=4"]
MARKER = "physics_marker_step"


def physics_marker_step(env, state, action):
    return PointGoal.step(env, state, action)


_marked = jax.jit(physics_marker_step, static_argnums=0)


class MarkedPointGoal(PointGoal):
    """PointGoal whose step is a named jitted function, so the lowered program shows each place
    that calls the physics as a ``call @physics_marker_step`` (JAX lowers a jitted function once
    and calls it from every place that uses it); ``traces`` counts the Python-level traces."""

    traces = 0

    def step(self, state, action):
        self.traces += 1
        return _marked(self, state, action)


def sticky_fn(obs, params, differentiable, cstate, key):
    """The toy P-controller that, with probability 0.3 per step, repeats its last action."""
    del differentiable
    fresh = jnp.clip(params["gain"] * (obs["desired_goal"] - obs["observation"]) / 0.2, -1.0, 1.0)
    action = jnp.where(jax.random.uniform(key) < 0.3, cstate, fresh)
    return action, action


STICKY = Controller("sticky_toy", sticky_fn, {"gain": 0.5}, stateful=True,
                    init_state_fn=lambda: jnp.zeros((2,), jnp.float32))


def make(n_eval, extra=(), env=None, controller=None):
    sets = SMALL + [f"train.eval.envs={n_eval}"] + list(extra)
    if controller is not None:
        sets += ["algo.residual=true", "env.controller=sticky_toy"]
    cfg = config.load(None, sets, check_env=False)
    return train.make_train(cfg, env or PointGoal(), controller)


def physics_call_paths(text: str, marker: str = MARKER) -> int:
    """How many places of a lowered module's ``main`` reach ``@marker`` (call paths through
    the private functions): the copies of the physics XLA compiles once calls are inlined."""
    bodies, name = {}, None
    for line in text.splitlines():
        m = re.search(r"func\.func (?:public |private )?@([\w.$-]+)\(", line)
        if m:
            name = m.group(1)
            bodies[name] = []
        elif name is not None:
            bodies[name] += re.findall(r"call @([\w.$-]+)\(", line)
    memo = {}

    def paths(f):
        if re.fullmatch(re.escape(marker) + r"(_\d+)?", f):  # one function per batch shape
            return 1
        if f not in memo:
            memo[f] = sum(paths(g) for g in bodies.get(f, []))
        return memo[f]

    return paths("main")


@pytest.mark.parametrize("n_eval,every", [(N, 1), (N // 2, 1), (2 * N, 1), (2 * N, 2)])
def test_lowered_epoch_calls_the_physics_from_one_place(n_eval, every):
    env = MarkedPointGoal()
    trainer = make(n_eval, [f"train.eval.every={every}"], env=env)
    ts = jax.eval_shape(lambda: trainer.init([0, 1]))
    text = trainer.epoch.lower(ts).as_text()
    assert physics_call_paths(text) == 1
    # Traced once too: the NaN placeholders of the phases without a rollout cost no re-trace.
    assert env.traces == 1
    # The marker is sound: a separate evaluation (the structure before) adds a second place.
    setup = trainer.setup
    two = jax.jit(lambda s, k: (reference.collect(setup, s, k), evaluate(
        reference.eval_venv(setup), train.make_policy(setup, s, True), None, k, True))).lower(
        jax.eval_shape(lambda: one_run(trainer).init(jax.random.key(0))), jax.random.key(1)).as_text()
    assert physics_call_paths(two) == 2


def eval_key(ts):
    return jax.random.split(ts.key, 3)[2]  # train_epoch's split: (next key, cycles, evaluation)


@pytest.mark.parametrize("n_eval", [N, N // 2])
@pytest.mark.parametrize("sticky", [False, True], ids=["scratch", "sticky_controller"])
def test_eval_metrics_equal_a_separate_evaluate_of_the_first_envs(n_eval, sticky):
    """Exact: the same episodes (per env, bit for bit) and sparse -1/0 rewards, so the means
    do not depend on the order XLA sums them in (which differs between the two programs)."""
    trainer = one_run(make(n_eval, controller=STICKY if sticky else None, env=PointGoal(reward_type="sparse")))
    setup = trainer.setup
    ts = trainer.init(jax.random.key(4))
    ts, _ = trainer.epoch(ts)  # a trained actor and normaliser, so the residual is not 0
    k_eval = eval_key(ts)
    new, metrics = trainer.epoch(ts)
    # The evaluation ran after the cycles with the parameters the epoch ends with (it changes
    # nothing), on the first n_eval envs of the batch: the old separate program on n_eval envs.
    ref = jax.jit(lambda s, k: evaluate(reference.eval_venv(setup), train.make_policy(setup, s, True), setup.controller, k,
                                        True))(new, k_eval)
    assert reference.eval_venv(setup).num_envs == n_eval
    for k in ("eval_success", "eval_return"):
        np.testing.assert_array_equal(metrics[k], ref[k], err_msg=k)
    alone = jax.jit(lambda s, k: reference.evaluation(setup, s, k))(new, k_eval)
    for k in ("eval_success", "eval_return"):
        np.testing.assert_array_equal(metrics[k], alone[k], err_msg=k)


@pytest.mark.parametrize("algo", ["td3", "sac"])
def test_each_learner_explores_in_training_and_acts_greedily_in_evaluation(algo):
    trainer = one_run(make(N, [f"algo.name={algo}"], env=PointGoal(reward_type="sparse")))
    setup = trainer.setup
    ts, _ = trainer.epoch(trainer.init(jax.random.key(8)))
    k_eval = eval_key(ts)
    new, metrics = trainer.epoch(ts)
    ref = jax.jit(lambda s, k: evaluate(reference.eval_venv(setup), train.make_policy(setup, s, True), None, k, True))(new, k_eval)
    for k in ("eval_success", "eval_return"):
        np.testing.assert_array_equal(metrics[k], ref[k], err_msg=k)
    # The traced flag picks the exploring residual (the same as the bool) when False.
    obs = setup.venv.reset(jax.random.key(9)).obs
    flag = jax.jit(lambda s, f: train.make_policy(setup, s, f)(obs, (), jax.random.key(10))[0])
    for det in (False, True):
        want = jax.jit(lambda s: train.make_policy(setup, s, det)(obs, (), jax.random.key(10))[0])(new)
        np.testing.assert_array_equal(flag(new, jnp.asarray(det)), want)
    assert not np.array_equal(flag(new, jnp.asarray(False)), flag(new, jnp.asarray(True)))


def test_more_eval_envs_than_training_envs_take_several_rollouts():
    n_eval = 2 * N + N // 2  # 2.5 batches: 3 rollouts, the first 20 of their 24 episodes
    trainer = one_run(make(n_eval))
    setup = trainer.setup
    assert setup.loop.eval_chunks == 3
    ts, _ = trainer.epoch(trainer.init(jax.random.key(5)))
    k_eval = eval_key(ts)
    new, metrics = trainer.epoch(ts)
    policy = train.make_policy(setup, new, True)
    per_env = [jax.jit(lambda k: episode_values(rollout(setup.venv, policy, None, k, True)))(k)
               for k in jax.random.split(k_eval, 3)]
    for k, name in (("success", "eval_success"), ("return", "eval_return")):
        values = np.concatenate([np.asarray(v[k]) for v in per_env])[:n_eval]
        np.testing.assert_allclose(metrics[name], values.mean(), rtol=1e-6, err_msg=name)


@pytest.mark.parametrize("n_eval", [N, 2 * N])
def test_training_equals_the_cycles_run_one_by_one(n_eval):
    """The evaluation phases leave training alone: the epoch's state and training metrics are
    those of ``cycle`` run ``cycles_per_epoch`` times with the epoch's keys."""
    trainer = one_run(make(n_eval, []))
    setup = trainer.setup
    ts0 = trainer.init(jax.random.key(6))

    def by_cycles(ts):
        key, k_cycles, _ = jax.random.split(ts.key, 3)
        ts = ts.replace(key=key)
        return jax.lax.scan(lambda s, k: reference.cycle(setup, s, k), ts, jax.random.split(k_cycles, C))

    ref_ts, ref_metrics = jax.jit(by_cycles)(ts0)
    new, metrics = jax.jit(lambda s: train.train_epoch(setup, s))(ts0)
    for a, b in zip(jax.tree_util.tree_leaves((ref_ts.algo, ref_ts.norm, ref_ts.buffer, ref_ts.key)),
                    jax.tree_util.tree_leaves((new.algo, new.norm, new.buffer, new.key))):
        np.testing.assert_array_equal(jax.random.key_data(a) if jnp.issubdtype(a.dtype, jax.dtypes.prng_key) else a,
                                      jax.random.key_data(b) if jnp.issubdtype(b.dtype, jax.dtypes.prng_key) else b)
    for k, v in ref_metrics.items():
        want = np.sum(v) if k in train.COUNTS else np.mean(v)
        np.testing.assert_allclose(metrics[k], want, rtol=1e-6, err_msg=k)


@pytest.mark.parametrize("n_eval", [N // 2, 2 * N])
def test_each_cycle_inserts_num_envs_episodes_and_evaluation_none(n_eval):
    trainer = one_run(make(n_eval, ["train.buffer_size=1000"]))  # 100 episodes of T = 10: none dropped
    ts = trainer.init(jax.random.key(7))
    T = trainer.setup.env.episode_length
    for epoch in range(2):
        ts, m = trainer.epoch(ts)
        assert int(m["buffer_episodes"]) == (epoch + 1) * C * N
        assert float(m["env_steps"]) == (epoch + 1) * C * N * T
        # The normaliser saw the training steps only: T observations per episode stored.
        np.testing.assert_allclose(float(ts.norm["observation"].count), (epoch + 1) * C * N * T)


def test_eval_every_skips_the_evaluation_phases_fewer_eval_envs():
    trainer = make(N // 2, ["train.eval.every=3"])
    ts = trainer.init([0, 1])
    every1 = make(N // 2)
    ts1 = every1.init([0, 1])
    for e in range(4):  # evaluated after epochs 2 (every 3rd) and 3 (the last)
        ts, m = trainer.epoch(ts)
        ts1, m1 = every1.epoch(ts1)
        for k in ("eval_success", "eval_return"):
            if e in (2, 3):
                np.testing.assert_array_equal(m[k], m1[k])
            else:
                assert np.all(np.isnan(m[k])), (e, k)
        np.testing.assert_array_equal(m["critic_loss"], m1["critic_loss"])
    assert "stablehlo.case" in trainer.epoch.lower(ts).as_text()


class DistancePointGoal(PointGoal):
    """PointGoal that also reports ``distance`` (to the goal) as an env metric."""

    def _with_distance(self, s):
        d = jnp.linalg.norm(s.obs["achieved_goal"] - s.obs["desired_goal"], axis=-1)
        return s.replace(metrics=dict(s.metrics, distance=d))

    def reset(self, key):
        return self._with_distance(super().reset(key))

    def step(self, state, action):
        return self._with_distance(super().step(state, action))


@pytest.mark.parametrize("n_eval", [N // 2, 2 * N])
def test_env_metrics_reach_the_evaluation_as_final_values(n_eval):
    """``eval_final_<metric>``: the env metric at each counted episode's last step, averaged
    over the first ``train.eval.envs`` episodes, checked against the rollouts' raw metric."""
    trainer = one_run(make(n_eval, env=DistancePointGoal()))
    setup = trainer.setup
    ts, _ = trainer.epoch(trainer.init(jax.random.key(11)))
    k_eval = eval_key(ts)
    new, metrics = trainer.epoch(ts)
    assert "eval_final_distance" in metrics and "eval_final_is_success" not in metrics
    policy = train.make_policy(setup, new, True)
    keys = train.eval_keys(setup, k_eval)
    trajs = [jax.jit(lambda k: rollout(setup.venv, policy, None, k, True))(k) for k in keys]
    # PointGoal never terminates early and does not diverge: the last step is the episode's.
    last = np.concatenate([np.asarray(t["metrics"]["distance"])[:, -1] for t in trajs])[:n_eval]
    assert np.all(np.concatenate([np.asarray(t["valid"]) for t in trajs]) == 1.0)
    np.testing.assert_allclose(metrics["eval_final_distance"], last.mean(), rtol=1e-5)
    assert float(metrics["eval_final_distance"]) > 0.0
