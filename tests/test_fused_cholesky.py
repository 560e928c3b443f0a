"""benchmarks/fused_cholesky.py: the entry-wise factor and solve equal JAX's, its patch swaps and
restores ``jax.scipy.linalg``'s functions and counts what is traced through it, and MJX's
physics of a contact scene under the patch agrees with the stock physics."""

import os
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "benchmarks"))
import fused_cholesky  # noqa: E402


def spd(n: int, batch: int, seed: int = 0) -> jax.Array:
    x = jax.random.normal(jax.random.PRNGKey(seed), (batch, n, n), jnp.float32)
    return x @ jnp.swapaxes(x, -1, -2) / n + 0.5 * jnp.eye(n, dtype=jnp.float32)


@pytest.mark.parametrize("lower", [False, True])
def test_factor_and_solve_equal_jax(lower):
    a = spd(11, 6)
    b = jax.random.normal(jax.random.PRNGKey(1), (6, 11), jnp.float32)
    ref = jax.scipy.linalg.cho_factor(a, lower=lower)
    got = fused_cholesky.cho_factor(a, lower=lower)
    tri = np.tril if lower else np.triu
    assert got[1] == lower
    np.testing.assert_allclose(tri(np.asarray(got[0])), tri(np.asarray(ref[0])), rtol=1e-5, atol=1e-5)
    off = np.broadcast_to(tri(np.ones((11, 11))) == 0, (6, 11, 11))
    np.testing.assert_array_equal(np.asarray(got[0]) == 0, off)  # zeros off the factor, nowhere on it
    # A vector right-hand side per matrix, vmapped as MJX calls it, and a matrix right-hand side.
    x = jax.vmap(lambda a, b: fused_cholesky.cho_solve(fused_cholesky.cho_factor(a, lower=lower), b))(a, b)
    np.testing.assert_allclose(np.asarray(a @ x[..., None])[..., 0], np.asarray(b), rtol=1e-4, atol=1e-4)
    bm = jax.random.normal(jax.random.PRNGKey(2), (6, 11, 3), jnp.float32)
    xm = fused_cholesky.cho_solve(got, bm)
    np.testing.assert_allclose(np.asarray(xm), np.asarray(jax.scipy.linalg.cho_solve(ref, bm)), rtol=1e-4, atol=1e-4)


def test_factor_rejects_a_non_square_input():
    with pytest.raises(ValueError, match=r"square matrices .*\(3, 4\)"):
        fused_cholesky.cho_factor(jnp.ones((3, 4)))


def test_patch_swaps_counts_and_restores():
    stock = jax.scipy.linalg.cho_factor, jax.scipy.linalg.cho_solve
    a = spd(4, 2)
    with fused_cholesky.patched() as counts:
        assert jax.scipy.linalg.cho_factor is not stock[0]
        c = jax.scipy.linalg.cho_factor(a)
        jax.scipy.linalg.cho_solve(c, a[:, 0])
        assert counts == {"cho_factor": 1, "cho_solve": 1}
    assert (jax.scipy.linalg.cho_factor, jax.scipy.linalg.cho_solve) == stock
    with pytest.raises(RuntimeError, match="inside"):
        with fused_cholesky.patched():
            raise RuntimeError("inside")
    assert (jax.scipy.linalg.cho_factor, jax.scipy.linalg.cho_solve) == stock


def test_mjx_contact_substeps_agree_under_the_patch():
    """A slider pushing a box across a floor (rpl_jax.testing.contact_scene) for a few substeps
    with every solver iteration: the same state with both linear-algebra paths (the factor is
    used by MJX's Newton solver and its mass matrix solve), and the patched physics really
    traced through the replacements. The benchmark runs FetchPush, whose compile costs the
    suite ~4x this scene's."""
    from mujoco import mjx

    from rpl_jax.testing.contact_scene import pushed_box

    model, d = pushed_box(2, tolerance=0.0)

    def substeps(d):
        return jax.lax.fori_loop(0, 3, lambda _, x: jax.vmap(mjx.step, in_axes=(None, 0))(model, x), d)

    stock = jax.jit(substeps)(d)
    with fused_cholesky.patched() as counts:
        fused = jax.jit(lambda d: substeps(d))(d)  # a new function: traced again, under the patch
    assert counts["cho_factor"] > 0 and counts["cho_solve"] > 0
    assert float(jnp.abs(stock.qvel).max()) > 1e-3  # the arm moved: the solver had work to do
    np.testing.assert_allclose(np.asarray(fused.qpos), np.asarray(stock.qpos), rtol=0, atol=1e-5)
    np.testing.assert_allclose(np.asarray(fused.qvel), np.asarray(stock.qvel), rtol=0, atol=1e-3)
