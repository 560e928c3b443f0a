"""A Cholesky factor and solve for small matrices written entry by entry, for one benchmark.

MJX's Newton solver factorises its ``nv x nv`` Hessian with ``jax.scipy.linalg.cho_factor`` and
solves with ``cho_solve`` in every solver iteration (``smooth.factor_m`` and ``solve_m`` do the
same with the mass matrix). Under ``vmap`` over thousands of envs the GPU runs that as a
cuSOLVER batched ``potrf``, two cuBLAS batched ``trsm`` and four pointer-table kernels, ~70 us
per call for FetchPush's 11 x 11 (a profiler trace of its training epoch on an H100). Here the
same arithmetic is spelled out on the matrix's entries, each a scalar per env, so that under
``vmap`` it is plain elementwise work on ``(batch,)`` vectors, which XLA can fuse into a few
kernels.

This is a measurement aid, not part of the library: ``patched()`` swaps the two
``jax.scipy.linalg`` functions process-wide while a benchmark traces the physics (as
``peer_brax.py`` restores a removed JAX function for brax), so that ``cholesky_cost.py`` can
time the physics with and without it. The numbers decide whether the change is worth proposing
to MJX; the library keeps stock MJX.
"""

from __future__ import annotations

import contextlib
import math

import jax
import jax.numpy as jnp


def _lower_entries(a: jax.Array) -> list[list[jax.Array]]:
    """The lower Cholesky factor of ``a`` (..., n, n) as rows of entries (each shape ``...``)."""
    n = a.shape[-1]
    rows: list[list[jax.Array]] = []
    for i in range(n):
        row: list[jax.Array] = []
        for j in range(i + 1):
            other = row if j == i else rows[j]
            s = a[..., i, j]
            for k in range(j):
                s = s - row[k] * other[k]
            row.append(jnp.sqrt(s) if i == j else s / rows[j][j])
        rows.append(row)
    return rows


def _matrix(rows: list[list[jax.Array]], n: int, upper: bool) -> jax.Array:
    zero = jnp.zeros_like(rows[0][0])
    full = [[rows[i][j] if j <= i else zero for j in range(n)] for i in range(n)]
    if upper:
        full = [list(col) for col in zip(*full)]
    return jnp.stack([jnp.stack(r, axis=-1) for r in full], axis=-2)


def cho_factor(a: jax.Array, lower: bool = False, overwrite_a: bool = False, check_finite: bool = True):
    """Like ``jax.scipy.linalg.cho_factor``: ``(c, lower)``, ``c`` the factor, zeros elsewhere."""
    del overwrite_a, check_finite
    a = jnp.asarray(a)
    if a.ndim < 2 or a.shape[-1] != a.shape[-2]:
        raise ValueError(f"cho_factor: expected square matrices (..., n, n), got shape {a.shape}")
    n = a.shape[-1]
    return _matrix(_lower_entries(a), n, upper=not lower), lower


def cho_solve(c_and_lower, b: jax.Array, overwrite_b: bool = False, check_finite: bool = True) -> jax.Array:
    """Like ``jax.scipy.linalg.cho_solve``: solves ``a x = b`` from ``cho_factor``'s result."""
    del overwrite_b, check_finite
    c, lower = c_and_lower
    n = c.shape[-1]
    # L[i][j] for j <= i: the lower factor, read from whichever triangle ``c`` holds.
    ell = [[c[..., i, j] if lower else c[..., j, i] for j in range(i + 1)] for i in range(n)]
    vector = b.ndim == c.ndim - 1
    bb = b[..., None] if vector else b
    rhs = [bb[..., i, :] for i in range(n)]
    # Rows of ``c`` broadcast against rows of ``b``: (..., ) -> (..., 1).
    col = lambda x: x[..., None]
    y: list[jax.Array] = []
    for i in range(n):  # L y = b
        s = rhs[i]
        for k in range(i):
            s = s - col(ell[i][k]) * y[k]
        y.append(s / col(ell[i][i]))
    x: list[jax.Array] = [jnp.zeros_like(y[0])] * n
    for i in reversed(range(n)):  # L^T x = y
        s = y[i]
        for k in range(i + 1, n):
            s = s - col(ell[k][i]) * x[k]
        x[i] = s / col(ell[i][i])
    out = jnp.stack(x, axis=-2)
    return out[..., 0] if vector else out


def flops(n: int) -> int:
    """Multiply-adds of one factor and one solve with one right-hand side (for the report)."""
    return math.comb(n + 1, 3) + n * n


@contextlib.contextmanager
def patched():
    """Within the block, ``jax.scipy.linalg.cho_factor`` / ``cho_solve`` are the functions above.

    Yields a dict counting the calls traced through each, so a caller can check that the
    physics it timed really went through them (a function traced before the block, or cached,
    would not). Only what is traced inside the block uses them. Restored on exit, also after
    an error.
    """
    mod = jax.scipy.linalg
    saved = mod.cho_factor, mod.cho_solve
    counts = {"cho_factor": 0, "cho_solve": 0}

    def counted(name, fn):
        def wrapper(*args, **kwargs):
            counts[name] += 1
            return fn(*args, **kwargs)

        return wrapper

    mod.cho_factor, mod.cho_solve = counted("cho_factor", cho_factor), counted("cho_solve", cho_solve)
    try:
        yield counts
    finally:
        mod.cho_factor, mod.cho_solve = saved
