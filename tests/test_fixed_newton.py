"""benchmarks/fixed_newton.py: the bounded loop equals a (vmapped) while loop that stops within
its bound, the patch swaps and restores MJX's solver entry and JAX's while_loop, and MJX's
physics of a contact scene under it has no data-dependent loop and agrees with the stock physics."""

import os
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "benchmarks"))
import fixed_newton  # noqa: E402
from rpl_jax.testing.jaxprs import primitive_names  # noqa: E402


def _halve(x):
    """Halve (x, n) until x < 1 or n == 6: a loop whose trip count depends on x."""
    def cond(c):
        return (c[0] >= 1.0) & (c[1] < 6)

    def body(c):
        return c[0] / 2.0, c[1] + 1
    return cond, body, (x, jnp.int32(0))


def test_bounded_while_equals_the_batched_while_loop():
    xs = jnp.array([0.5, 3.0, 17.0, 1000.0])  # 0, 2, 5 and (capped) 6 bodies
    want = jax.vmap(lambda x: jax.lax.while_loop(*_halve(x)))(xs)
    got = jax.vmap(lambda x: fixed_newton.bounded_while(6, *_halve(x)))(xs)
    for g, w in zip(got, want):
        np.testing.assert_array_equal(np.asarray(g), np.asarray(w))
    np.testing.assert_array_equal(np.asarray(got[1]), [0, 2, 5, 6])
    jaxpr = jax.make_jaxpr(lambda x: fixed_newton.bounded_while(6, *_halve(x)))(1.0)
    assert "while" not in {e.primitive.name for e in jaxpr.jaxpr.eqns}
    with pytest.raises(ValueError, match="max_iter"):
        fixed_newton.bounded_while(0, *_halve(1.0))


def test_patch_swaps_counts_and_restores():
    from mujoco.mjx._src import solver

    stock_solve, stock_while = solver.solve, jax.lax.while_loop
    with fixed_newton.patched() as counts:
        assert solver.solve is not stock_solve and jax.lax.while_loop is stock_while  # swapped only inside solve
        assert counts == {"solve": 0, "while_loop": 0}
    assert (solver.solve, jax.lax.while_loop) == (stock_solve, stock_while)
    with pytest.raises(RuntimeError, match="inside"):
        with fixed_newton.patched():
            raise RuntimeError("inside")
    assert (solver.solve, jax.lax.while_loop) == (stock_solve, stock_while)


def test_mjx_contact_substeps_agree_without_a_data_dependent_loop():
    """A slider pushing a box across a floor (rpl_jax.testing.contact_scene; the benchmark runs
    FetchPush, whose compile costs the suite ~4x this scene's)."""
    from mujoco import mjx

    from rpl_jax.testing.contact_scene import pushed_box

    model, d = pushed_box(2)

    def substeps(d):
        return jax.lax.fori_loop(0, 3, lambda _, x: jax.vmap(mjx.step, in_axes=(None, 0))(model, x), d)

    def primitives(fn):
        return primitive_names(jax.make_jaxpr(fn)(d))

    stock = jax.jit(substeps)(d)
    stock_prims = primitives(substeps)
    with fixed_newton.patched() as counts:
        fixed_prims = primitives(lambda d: substeps(d))
        fixed = jax.jit(lambda d: substeps(d))(d)  # a new function: traced again, under the patch
    assert counts["solve"] > 0 and counts["while_loop"] > 0
    # Stock: the Newton while_loop inside the substeps' scan (the line search is a scan); patched:
    # that loop is a scan too, and no data-dependent loop is left.
    assert stock_prims.count("while") == 1 and fixed_prims.count("while") == 0
    assert fixed_prims.count("scan") == stock_prims.count("scan") + 1
    assert float(jnp.abs(stock.qvel).max()) > 1e-3  # the arm moved: the solver had work to do
    np.testing.assert_allclose(np.asarray(fixed.qpos), np.asarray(stock.qpos), rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(fixed.qvel), np.asarray(stock.qvel), rtol=0, atol=1e-4)
