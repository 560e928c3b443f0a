"""DDPG/TD3 exploration noise and its per-env spread (``algo.noise_spread``)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rpl_jax import config
from rpl_jax.algos.common import explore, noise_scale

N, A, DRAWS = 5, 4, 4000


def hp_for(**over):
    cfg = config.load(None, [f"algo.{k}={v}" for k, v in over.items()], check_env=False)
    return config.hparams(cfg, A)


def seed_002_explore(key, action, noise_eps, random_eps):
    """A.1 exploration as written before the spread existed (the reference at spread 0)."""
    k_noise, k_rand, k_mask = jax.random.split(key, 3)
    noisy = jnp.clip(action + noise_eps * jax.random.normal(k_noise, action.shape), -1.0, 1.0)
    random = jax.random.uniform(k_rand, action.shape, minval=-1.0, maxval=1.0)
    use_random = jax.random.uniform(k_mask, action.shape[:-1] + (1,)) < random_eps
    return jnp.where(use_random, random, noisy)


def draws(hp, action):
    keys = jax.random.split(jax.random.key(7), DRAWS)
    return np.asarray(jax.jit(jax.vmap(lambda k: explore(k, action, hp)))(keys))  # [DRAWS, N, A]


ACTION = jnp.tile(jnp.array([0.1, -0.2, 0.0, 0.3], jnp.float32), (N, 1))


def test_no_spread_is_the_seed_exploration_bit_for_bit():
    hp = hp_for()
    keys = jax.random.split(jax.random.key(3), 50)
    got = jax.vmap(lambda k: explore(k, ACTION, hp))(keys)
    want = jax.vmap(lambda k: seed_002_explore(k, ACTION, 0.2, 0.3))(keys)
    np.testing.assert_array_equal(np.asarray(got), np.asarray(want))


def test_full_spread_ladders_the_noise_from_none_to_full():
    out = draws(hp_for(noise_spread=1.0), ACTION)
    # Env 0 is noise-free: every draw is the policy's own action.
    np.testing.assert_array_equal(out[:, 0], np.broadcast_to(np.asarray(ACTION[0]), out[:, 0].shape))
    # Each noise alone, to measure it: random actions with a negligible Gaussian, then the
    # Gaussian with no random actions.
    rand_only = draws(hp_for(noise_spread=1.0, noise_eps=1e-4), ACTION)
    gauss_only = draws(hp_for(noise_spread=1.0, random_eps=0.0), ACTION)
    for i in range(1, N):
        scale = i / (N - 1)
        is_random = np.any(np.abs(rand_only[:, i] - np.asarray(ACTION[i])) > 1e-2, axis=-1)
        assert abs(is_random.mean() - 0.3 * scale) < 0.03, (i, is_random.mean())
        # Dimension 2 (a = 0) is never clipped at these scales: its std is noise_eps * scale.
        assert abs(gauss_only[:, i, 2].std() - 0.2 * scale) < 0.01, (i, gauss_only[:, i, 2].std())


def test_spread_scale_values_and_edge_cases():
    np.testing.assert_allclose(np.asarray(noise_scale((5, 3), jnp.float32(0.5))).ravel(),
                               [0.5, 0.625, 0.75, 0.875, 1.0])
    np.testing.assert_array_equal(np.asarray(noise_scale((5, 3), jnp.float32(0.0))).ravel(), np.ones(5))
    # One env, or an unbatched action, keeps the full noise.
    assert float(noise_scale((1, 3), jnp.float32(1.0)).ravel()[0]) == 1.0
    assert float(noise_scale((3,), jnp.float32(1.0)).ravel()[0]) == 1.0


@pytest.mark.parametrize("value", [-0.1, 1.5])
def test_spread_outside_the_unit_interval_is_refused(value):
    with pytest.raises(ValueError, match=rf"algo.noise_spread: must be in \[0, 1\], got {value}"):
        config.load(None, [f"algo.noise_spread={value}"], check_env=False)


def test_spread_with_sac_is_refused():
    with pytest.raises(ValueError, match=r"algo.noise_spread: 0.5 needs algo.name ddpg or td3"):
        config.load(None, ["algo.name=sac", "algo.noise_spread=0.5"], check_env=False)
