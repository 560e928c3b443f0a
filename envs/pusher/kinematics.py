"""Planar three-link arm kinematics, pure ``jnp`` (one arm; vmap for a batch).

Joint angles ``q = (q1, q2, q3)`` are relative; link ``i`` has length ``L_i``. Task
coordinates are the tip centre ``(x, y)`` and the tip link heading ``phi = q1 + q2 + q3``:

    x = L1 c1 + L2 c12 + L3 c123,   y = L1 s1 + L2 s12 + L3 s123
"""

from __future__ import annotations

import jax.numpy as jnp


def _headings(q):
    return jnp.cumsum(q)  # absolute heading of each link: q1, q1 + q2, q1 + q2 + q3


def forward(q, links):
    """Tip centre ``[2]`` and heading ``phi`` (scalar) of joint angles ``q [3]``."""
    h = _headings(q)
    tip = jnp.stack([jnp.sum(links * jnp.cos(h)), jnp.sum(links * jnp.sin(h))])
    return tip, h[2]


def jacobian(q, links):
    """``[3, 3]`` Jacobian of ``(x, y, phi)`` w.r.t. ``q``; column j moves links j..3."""
    h = _headings(q)
    # Link i contributes to the columns j <= i: d(x, y)/dq_j = sum_{i >= j} L_i (-s_i, c_i).
    lx, ly = -links * jnp.sin(h), links * jnp.cos(h)
    upper = jnp.triu(jnp.ones((3, 3), q.dtype))  # upper[j, i] = 1 for i >= j
    return jnp.stack([upper @ lx, upper @ ly, jnp.ones(3, q.dtype)])


def inverse(tip, phi, links, elbow):
    """Joint angles ``[3]`` putting the tip centre at ``tip [2]`` with heading ``phi``.

    ``elbow`` (+1 / -1) picks the branch. Targets out of reach are clamped to the boundary.
    """
    wrist = tip - links[2] * jnp.stack([jnp.cos(phi), jnp.sin(phi)])
    l1, l2 = links[0], links[1]
    c2 = (jnp.sum(wrist**2) - l1**2 - l2**2) / (2 * l1 * l2)
    q2 = elbow * jnp.arccos(jnp.clip(c2, -1.0, 1.0))
    q1 = jnp.arctan2(wrist[1], wrist[0]) - jnp.arctan2(l2 * jnp.sin(q2), l1 + l2 * jnp.cos(q2))
    return jnp.stack([q1, q2, phi - q1 - q2])
