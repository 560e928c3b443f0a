import jax
import jax.numpy as jnp
import numpy as np

from rpl_jax.normalizer import init_stats, normalize, update_stats


def test_streaming_stats_match_numpy_in_float32():
    # A large offset with a small spread: a float32 sum of squares would cancel to garbage.
    rng = np.random.default_rng(0)
    batches = [1000.0 + 0.1 * rng.standard_normal((257, 3)).astype(np.float32) for _ in range(40)]
    stats = init_stats(3)
    update = jax.jit(update_stats)
    for b in batches:
        stats = update(stats, jnp.asarray(b))
    full = np.concatenate(batches).astype(np.float64)
    np.testing.assert_allclose(stats.count, len(full))
    np.testing.assert_allclose(stats.mean, full.mean(0), rtol=1e-6)
    np.testing.assert_allclose(np.sqrt(stats.var), full.std(0), rtol=1e-3)


def test_mask_drops_rows_and_leading_axes_flatten():
    x = jnp.arange(24.0).reshape(2, 4, 3)
    mask = jnp.array([[1, 1, 0, 0], [1, 0, 0, 0]])
    stats = update_stats(init_stats(3), x, mask)
    kept = np.asarray(x).reshape(-1, 3)[np.asarray(mask).reshape(-1) > 0]
    np.testing.assert_allclose(stats.count, 3)
    np.testing.assert_allclose(stats.mean, kept.mean(0), rtol=1e-6)
    np.testing.assert_allclose(stats.var, kept.var(0), rtol=1e-5)


def test_normalize_clips_and_floors_std():
    stats = update_stats(init_stats(2), jnp.array([[0.0, 0.0], [2.0, 0.0]]))  # std 1 and 0
    out = normalize(stats, jnp.array([[11.0, 0.003]]), clip=5.0, eps=0.01)
    np.testing.assert_allclose(out, [[5.0, 0.3]], rtol=1e-5)


def test_empty_stats_are_identity_up_to_eps():
    out = normalize(init_stats(2), jnp.array([0.5, -0.5]), clip=5.0, eps=1.0)
    np.testing.assert_allclose(out, [0.5, -0.5])
