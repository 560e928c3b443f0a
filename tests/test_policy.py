"""The residual policy as one value (rpl_jax.policy.ResidualPolicy): it is its controller at
init, it is a pytree (one compile serves every seed's parameters), and an exported one loads
without anything of training."""

import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from rpl_jax import config, export
from rpl_jax.algos.common import residual_action
from rpl_jax.policy import ResidualPolicy, initial_policy
from rpl_jax.rollout import sum_in_step_order
from rpl_jax.testing import joint_probe

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module", autouse=True)
def toy_task():
    envs.register("PointGoal", "rpl_jax.testing.probe_envs:PointGoal",
                  {"toy": "rpl_jax.testing.joint_probe:tunable_toy_controller"})


def cfg_of(*overrides):
    return config.load(None, joint_probe.SMALL + ["env.name=PointGoal", *overrides], check_env=False)


def moved(policy: ResidualPolicy, seed: int) -> ResidualPolicy:
    """``policy`` with every actor parameter perturbed (a residual that is not 0)."""
    leaves, tree = jax.tree_util.tree_flatten(policy.actor)
    keys = jax.random.split(jax.random.key(seed), len(leaves))
    noisy = [x + 0.3 * jax.random.normal(k, x.shape) for x, k in zip(leaves, keys)]
    return policy.replace(actor=jax.tree_util.tree_unflatten(tree, noisy))


def observations(env, n=6):
    return jax.vmap(env.reset)(jax.random.split(jax.random.key(1), n)).obs


@pytest.mark.parametrize("algo", ["ddpg", "sac"])
def test_a_fresh_policy_acts_as_its_controller(algo):
    env, ctrl = envs.make_with_controller("PointGoal", "toy")
    policy = initial_policy(cfg_of(f"algo.name={algo}"), env, ctrl, jax.random.key(0))
    obs = observations(env)
    got = jax.vmap(lambda o: policy.act(o, (), jax.random.key(2))[0])(obs)
    np.testing.assert_array_equal(got, jax.vmap(ctrl)(obs))
    assert not np.any(np.asarray(policy.residual(obs, jax.random.key(2))))


def test_act_adds_the_scaled_residual_to_the_controller_and_clips():
    env, ctrl = envs.make_with_controller("PointGoal", "toy")
    policy = moved(initial_policy(cfg_of("algo.residual_scale=0.3"), env, ctrl, jax.random.key(0)), 1)
    obs = observations(env)
    got = jax.vmap(lambda o: policy.act(o, (), jax.random.key(2))[0])(obs)
    residual = policy.residual(obs, jax.random.key(2))
    assert np.abs(np.asarray(residual)).max() > 1e-3
    np.testing.assert_array_equal(got, residual_action(jax.vmap(ctrl)(obs), residual, 0.3))


@pytest.mark.parametrize("controller", ["toy", None])
def test_a_batch_of_envs_acts_as_each_env_alone(controller):
    """``act_envs`` (what training collects and evaluates with) and ``act`` (what an export
    deploys) compose the same action; the batch also returns the residual it stores."""
    env, ctrl = envs.make_with_controller("PointGoal", "toy")
    ctrl = ctrl if controller else None
    policy = moved(initial_policy(cfg_of("algo.residual_scale=0.3"), env, ctrl, jax.random.key(0)), 1)
    obs = observations(env)
    action, residual, _ = policy.act_envs(obs, (), jax.random.key(2))
    alone = jax.vmap(lambda o: policy.act(o, (), jax.random.key(2))[0])(obs)
    np.testing.assert_allclose(action, alone, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(residual, policy.residual(obs, jax.random.key(5)))  # deterministic: key unused
    assert np.abs(np.asarray(residual)).max() > 1e-3


def test_one_compile_serves_every_seeds_parameters(tmp_path):
    env, ctrl = envs.make_with_controller("PointGoal", "toy")
    cfg = cfg_of()
    policies = [moved(initial_policy(cfg, env, ctrl, jax.random.key(s)), s) for s in range(2)]
    for s, p in enumerate(policies):
        export.save_policy(str(tmp_path / f"seed_{s}"), cfg, p.actor, p.norm, seed=s)
    traces = []

    @jax.jit
    def act(policy, obs):  # the policy as an argument: its arrays traced, its functions static
        traces.append(1)
        return jax.vmap(lambda o: policy.act(o, (), jax.random.key(3))[0])(obs)

    obs = observations(env)
    _, first = export.load_residual_policy(str(tmp_path / "seed_0"))
    for s, p in enumerate(policies):
        _, loaded = export.load_residual_policy(str(tmp_path / f"seed_{s}"))
        got = act(first.with_params(loaded.params), obs)  # the first's program, this seed's parameters
        want = jax.jit(jax.vmap(lambda o: p.act(o, (), jax.random.key(3))[0]))(obs)
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7)
        _, apply, params, _ = export.load_policy_apply(str(tmp_path / f"seed_{s}"))
        np.testing.assert_array_equal(jax.jit(jax.vmap(lambda o: apply(params, o, (), jax.random.key(3))[0]))(obs),
                                      act(loaded, obs))
    assert not np.allclose(act(first, obs), act(first.with_params(policies[1].params), obs))
    assert len(traces) == 3  # the first's program, then one per separately loaded policy (other functions)


def test_loading_an_exported_policy_builds_nothing_of_training():
    # No training Setup: neither the training loop nor its replay is imported.
    code = ("import sys\n"
            "from rpl_jax.export import load_residual_policy\n"
            f"env, policy = load_residual_policy({os.path.join(ROOT, 'pretrained', 'screwcap_pd', 'seed_0')!r})\n"
            "print(sorted(m for m in ('rpl_jax.train', 'rpl_jax.sharded_buffer') if m in sys.modules))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "JAX_PLATFORMS": "cpu"})
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().splitlines()[-1] == "[]"


def test_sum_in_step_order_adds_the_steps_one_after_another():
    x = jax.random.normal(jax.random.key(0), (5, 37)) * jnp.logspace(-4, 4, 37)
    want = np.zeros(5, np.float32)
    for t in range(x.shape[1]):
        want = want + np.asarray(x[:, t])
    np.testing.assert_array_equal(sum_in_step_order(x), want)
