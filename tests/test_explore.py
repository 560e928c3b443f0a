"""DDPG/TD3 exploration noise (Residual Policy Learning report, appendix A.1)."""

import jax
import jax.numpy as jnp
import numpy as np

from rpl_jax import config
from rpl_jax.algos.common import explore

N, A, DRAWS = 5, 4, 4000


def hp_for(**over):
    cfg = config.load(None, [f"algo.{k}={v}" for k, v in over.items()], check_env=False)
    return config.hparams(cfg, A)


def a1_explore(key, action, noise_eps, random_eps):
    """A.1 exploration written out: Gaussian noise, clip, then a uniform action at random_eps."""
    k_noise, k_rand, k_mask = jax.random.split(key, 3)
    noisy = jnp.clip(action + noise_eps * jax.random.normal(k_noise, action.shape), -1.0, 1.0)
    random = jax.random.uniform(k_rand, action.shape, minval=-1.0, maxval=1.0)
    use_random = jax.random.uniform(k_mask, action.shape[:-1] + (1,)) < random_eps
    return jnp.where(use_random, random, noisy)


def draws(hp, action):
    keys = jax.random.split(jax.random.key(7), DRAWS)
    return np.asarray(jax.jit(jax.vmap(lambda k: explore(k, action, hp)))(keys))  # [DRAWS, N, A]


ACTION = jnp.tile(jnp.array([0.1, -0.2, 0.0, 0.3], jnp.float32), (N, 1))


def test_explore_is_the_a1_exploration_bit_for_bit():
    hp = hp_for()
    keys = jax.random.split(jax.random.key(3), 50)
    got = jax.vmap(lambda k: explore(k, ACTION, hp))(keys)
    want = jax.vmap(lambda k: a1_explore(k, ACTION, 0.2, 0.3))(keys)
    np.testing.assert_array_equal(np.asarray(got), np.asarray(want))


def test_every_env_explores_with_the_configured_noises():
    # Each noise alone, to measure it: random actions with a negligible Gaussian, then the
    # Gaussian with no random actions.
    rand_only = draws(hp_for(noise_eps=1e-4), ACTION)
    gauss_only = draws(hp_for(random_eps=0.0), ACTION)
    for i in range(N):
        is_random = np.any(np.abs(rand_only[:, i] - np.asarray(ACTION[i])) > 1e-2, axis=-1)
        assert abs(is_random.mean() - 0.3) < 0.03, (i, is_random.mean())
        # Dimension 2 (a = 0) is never clipped at this scale: its std is noise_eps.
        assert abs(gauss_only[:, i, 2].std() - 0.2) < 0.01, (i, gauss_only[:, i, 2].std())
