"""Each learner must learn the analytic Q of the probe tasks (within 0.1)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rpl_jax import config
from rpl_jax.testing import probe_envs
from rpl_jax.testing.reference import one_run
from rpl_jax.train import make_train, policy_input

GAMMA = 0.5
ALGOS = ("ddpg", "td3", "sac")

# (env class, query observations [B, 1], query actions [B, 1])
PROBES = {
    "ConstantReward": (probe_envs.ConstantReward, [[0.0], [0.0]], [[-0.5], [0.5]]),
    "ObsReward": (probe_envs.ObsReward, [[1.0], [-1.0]], [[0.0], [0.3]]),
    "TwoStep": (probe_envs.TwoStep, [[0.0], [1.0]], [[0.0], [0.0]]),
    "ActionReward": (probe_envs.ActionReward, [[0.3], [-0.3], [0.0], [0.2]], [[0.3], [0.0], [0.5], [-0.2]]),
    "Truncated": (probe_envs.Truncated, [[0.0], [0.0]], [[0.2], [-0.2]]),
}


def probe_config(algo: str, bootstraps: bool):
    overrides = [f"algo.name={algo}", "algo.hidden=32", "algo.depth=2", "algo.batch_size=64", "algo.action_l2=0",
                 f"algo.gamma={GAMMA}", "algo.target_update=step", "algo.polyak=0.9", "train.num_envs=16",
                 "train.eval.envs=2", "train.cycles_per_epoch=10", "train.updates_per_cycle=25",
                 "train.buffer_size=2000", "train.her.strategy=none"]
    if algo == "sac":
        # A fixed temperature: 0 where the target bootstraps (the analytic Q has no entropy
        # bonus), else 0.2 to keep exploring (one-step targets are r whatever alpha is).
        overrides += [f"algo.sac.init_alpha={0.0 if bootstraps else 0.2}", "algo.sac.learn_alpha=false"]
    return config.load(None, overrides, check_env=False)


@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.parametrize("probe", list(PROBES))
def test_q_matches_analytic_value(algo, probe):
    env_cls, obs, action = PROBES[probe]
    env = env_cls()
    trainer = one_run(make_train(probe_config(algo, env.episode_length > 1), env))
    ts = trainer.init(jax.random.key(0))
    for _ in range(5):
        ts, metrics = trainer.epoch(ts)
    obs, action = jnp.asarray(obs), jnp.asarray(action)
    q = trainer.setup.algo.q(ts.algo, policy_input(trainer.setup, ts.norm, ts.hp, obs), action)
    expected = env.q(obs, action, GAMMA)
    np.testing.assert_allclose(q, jnp.broadcast_to(expected, q.shape), atol=0.1)
    if probe == "ActionReward":  # the greedy action follows the observation
        x = policy_input(trainer.setup, ts.norm, ts.hp, obs)
        a = trainer.setup.algo.act(ts.algo, x, jax.random.key(1), ts.hp, True)
        np.testing.assert_allclose(a, obs, atol=0.15)


def test_td_target_clip_bounds_and_identity_when_unset():
    from rpl_jax.algos.common import Batch, td_target

    batch = Batch(x=jnp.zeros((3, 1)), action=jnp.zeros((3, 1)), reward=jnp.array([-1.0, 0.0, -1.0]),
                  terminated=jnp.array([0.0, 0.0, 1.0]), next_x=jnp.zeros((3, 1)))
    next_q = jnp.array([-80.0, 3.0, -80.0])
    free = config.hparams(config.load(None, ["algo.gamma=0.98"], check_env=False), 1)
    np.testing.assert_array_equal(td_target(batch, next_q, free), batch.reward + 0.98 * jnp.array([1.0, 1.0, 0.0]) * next_q)
    clipped = free.replace(target_min=jnp.float32(-50.0), target_max=jnp.float32(0.0))
    np.testing.assert_allclose(td_target(batch, next_q, clipped), [-50.0, 0.0, -1.0])
    with pytest.raises(ValueError, match=r"algo.target_min: removed: every learner clips its TD targets to the task's"):
        config.load(None, ["algo.target_min=-50"], check_env=False)
