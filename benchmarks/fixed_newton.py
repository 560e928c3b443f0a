"""MJX's Newton loop with a fixed trip count, for one benchmark.

MJX's constraint solver (``mujoco.mjx._src.solver.solve``) iterates with ``jax.lax.while_loop``
until it converges or reaches ``opt.iterations``. On a GPU a loop whose trip count XLA cannot
prove waits for the device at every iteration: the predicate is copied to the host and the
host blocks until the stream drains (XLA's ``WhileThunk``), about 5 times per substep and 100
per FetchPush control step. Under ``vmap`` the batched loop already runs until the slowest env
converges, which under a controller is nearly always the full count (docs/performance.md,
"What it costs, and why"), so
a ``lax.scan`` of ``opt.iterations`` steps that keeps each env's state once its own condition
fails computes the same states without waiting on the host.

This is a measurement aid, not part of the library: ``patched()`` wraps ``solver.solve`` so that
``jax.lax.while_loop`` is the bounded loop below while MJX's solver is traced (its line search
is a scan already), and ``cholesky_cost.py`` times the physics with and without it. The numbers
decide whether a fixed-count mode is worth proposing to MJX; the library keeps stock MJX.
"""

from __future__ import annotations

import contextlib
import functools

import jax
import jax.numpy as jnp


def bounded_while(max_iter: int, cond_fun, body_fun, init_val):
    """``lax.while_loop(cond_fun, body_fun, init_val)`` for a loop known to stop within
    ``max_iter`` bodies: ``max_iter`` scan steps, each applying the body only where the
    condition still holds (under ``vmap``, per env, as the batched while loop does)."""
    if max_iter < 1:
        raise ValueError(f"max_iter must be a positive integer, got {max_iter!r}")

    def step(val, _):
        go = cond_fun(val)
        new = body_fun(val)
        return jax.tree_util.tree_map(lambda n, o: jnp.where(go, n, o), new, val), None

    return jax.lax.scan(step, init_val, None, length=max_iter)[0]


@contextlib.contextmanager
def patched():
    """Within the block, MJX's solver runs :func:`bounded_while` with ``opt.iterations`` steps.

    Yields a dict counting the solves traced through the wrapper (``solve``) and the loops it
    replaced (``while_loop``), so a caller can check that the physics it timed went through it.
    Restored on exit, also after an error.
    """
    from mujoco.mjx._src import solver

    original = solver.solve
    counts = {"solve": 0, "while_loop": 0}

    def solve(m, d):
        counts["solve"] += 1
        saved = jax.lax.while_loop

        def fixed(cond_fun, body_fun, init_val):
            counts["while_loop"] += 1
            return bounded_while(int(m.opt.iterations), cond_fun, body_fun, init_val)

        jax.lax.while_loop = fixed
        try:
            return original(m, d)
        finally:
            jax.lax.while_loop = saved

    solver.solve = functools.wraps(original)(solve)
    try:
        yield counts
    finally:
        solver.solve = original
