"""Rotation helpers of the peg-in-hole task and its controller, pure ``jnp`` on single
poses: (w, x, y, z) quaternions (MuJoCo's order), rotation vectors (axis times angle), and
the peg-hole measures of the success test."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from envs.peg.options import HOLE_OFFSET, PEG_LENGTH


def norm(x: jax.Array) -> jax.Array:
    """Euclidean norm over the last axis with a finite gradient at 0."""
    return jnp.sqrt(jnp.sum(x**2, axis=-1) + 1e-12)


def quat_conj(q: jax.Array) -> jax.Array:
    return q * jnp.array([1.0, -1.0, -1.0, -1.0], q.dtype)


def quat_mul(a: jax.Array, b: jax.Array) -> jax.Array:
    """Hamilton product ``a b`` of (w, x, y, z) quaternions, ``[4] x [4] -> [4]``."""
    aw, av, bw, bv = a[0], a[1:], b[0], b[1:]
    return jnp.concatenate([jnp.reshape(aw * bw - jnp.dot(av, bv), (1,)), aw * bv + bw * av + jnp.cross(av, bv)])


def rotate(q: jax.Array, v: jax.Array) -> jax.Array:
    """``v`` turned by the unit quaternion ``q`` (frame to world)."""
    w, u = q[0], q[1:]
    t = 2.0 * jnp.cross(u, v)
    return v + w * t + jnp.cross(u, t)


def quat_from_rotvec(r: jax.Array) -> jax.Array:
    """Unit quaternion of the rotation vector ``r`` (smooth at 0)."""
    angle = norm(r)
    half = 0.5 * angle
    # sin(a/2)/a, with its series below 1e-4 rad
    k = jnp.where(angle < 1e-4, 0.5 - angle**2 / 48.0, jnp.sin(half) / jnp.maximum(angle, 1e-4))
    return jnp.concatenate([jnp.cos(half)[None], k * r])


def rotvec_from_quat(q: jax.Array) -> jax.Array:
    """Rotation vector (angle in [0, pi]) of a unit quaternion."""
    q = jnp.where(q[0] < 0, -q, q)
    s = norm(q[1:])
    return 2.0 * jnp.arctan2(s, q[0]) * q[1:] / s


def quat_between(u: jax.Array, v: jax.Array) -> jax.Array:
    """The shortest-arc unit quaternion turning unit vector ``u`` onto unit vector ``v``
    (for antiparallel vectors, a half turn about an axis perpendicular to ``u``)."""
    c = jnp.dot(u, v)
    axis = jnp.cross(u, v)
    # antiparallel: any perpendicular axis; take u x e where e is u's smallest component's axis
    e = jnp.eye(3, dtype=u.dtype)[jnp.argmin(jnp.abs(u))]
    perp = jnp.cross(u, e)
    perp = perp / norm(perp)
    q = jnp.concatenate([(1.0 + c)[None], axis])
    q = jnp.where(c < -1.0 + 1e-6, jnp.concatenate([jnp.zeros((1,), u.dtype), perp]), q)
    return q / norm(q)


def peg_frame(hand_pos: jax.Array, hand_quat: jax.Array) -> tuple:
    """``(base, axis)`` of the peg held by hand 0: its base is the hand's origin, its axis the
    hand's z (base to tip)."""
    return hand_pos, rotate(hand_quat, jnp.array([0.0, 0.0, 1.0], hand_pos.dtype))


def hole_frame(hand_pos: jax.Array, hand_quat: jax.Array) -> tuple:
    """``(centre, normal)`` of the hole held by hand 1: ``HOLE_OFFSET`` along the hand's x, the
    panel's normal the hand's z (the side the peg comes from)."""
    centre = hand_pos + rotate(hand_quat, jnp.array([HOLE_OFFSET, 0.0, 0.0], hand_pos.dtype))
    return centre, rotate(hand_quat, jnp.array([0.0, 0.0, 1.0], hand_pos.dtype))


def peg_hole_measures(peg_base: jax.Array, peg_axis: jax.Array, hole_centre: jax.Array,
                      hole_normal: jax.Array) -> tuple:
    """``(parallel, perpendicular, cos)``, robosuite's ``_compute_orientation``: with ``c`` the
    peg's centre and ``v`` its unit axis, ``parallel = (hole - c) . v`` (signed),
    ``perpendicular = |v x (c - hole)|`` and ``cos = |normal . v|``. Broadcasts over leading axes."""
    v = peg_axis / norm(peg_axis)[..., None]
    centre = peg_base + 0.5 * PEG_LENGTH * v
    rel = hole_centre - centre
    parallel = jnp.sum(rel * v, axis=-1)
    perpendicular = norm(jnp.cross(v, -rel))
    cos = jnp.abs(jnp.sum(hole_normal * v, axis=-1)) / norm(hole_normal)
    return parallel, perpendicular, cos
