"""Designed box trajectory and the contact point / force that realise it (Chen, Dai and
Kövecses' pusher paper): :func:`pose` derives the motion, :func:`body_plan` the wrench.

Poses are ``(x, y, theta)``; 2-D cross product ``a x b = a_x b_y - a_y b_x``; ``J = [[0, -1],
[1, 0]]`` turns a vector by +90 deg; ``R(a)`` is the rotation by ``a``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

_EPS_V = 1e-6  # m/s: smooths |v_i| where a corner sits on the pole


class BoxSpec(NamedTuple):
    """Nominal box and tip the design is made for (floats or scalar arrays).

    Attributes: mass (kg), friction (box-floor Coulomb), half_size ``(hx, hy)`` (m), tip_radius
    (m), gravity (m s^-2).
    """

    mass: float
    friction: float
    half_size: tuple
    tip_radius: float
    gravity: float


class BodyPlan(NamedTuple):
    """Body-frame push, constant along a trajectory.

    Attributes:
      force: ``[2]`` pushing force ``F`` on the box (N).
      offset: contact offset ``s_c`` along the +x face (m, after clipping).
      pole: ``[2]`` pole ``c_b`` relative to the box centre (m).
      omega: angular rate (rad/s).
    """

    force: jnp.ndarray
    offset: jnp.ndarray
    pole: jnp.ndarray
    omega: jnp.ndarray


class Desired(NamedTuple):
    """World-frame design at one phase. pose ``[3]``, twist ``[3]`` (vx, vy, omega), tip ``[2]``
    and tip_vel ``[2]`` (tip centre target), force ``[2]`` (N, applied by the tip on the box)."""

    pose: jnp.ndarray
    twist: jnp.ndarray
    tip: jnp.ndarray
    tip_vel: jnp.ndarray
    force: jnp.ndarray


def rot(a):
    """``[2, 2]`` rotation by ``a`` (rad)."""
    c, s = jnp.cos(a), jnp.sin(a)
    return jnp.stack([jnp.stack([c, -s]), jnp.stack([s, c])])


def _perp(v):
    return jnp.stack([-v[..., 1], v[..., 0]], axis=-1)  # J v


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def pole(start, goal):
    """Centre of rotation ``[2]`` taking pose ``start [3]`` to ``goal [3]`` (needs D != 0)."""
    d = goal[2] - start[2]
    c, s = jnp.cos(d), jnp.sin(d)
    rhs = goal[:2] - rot(d) @ start[:2]
    inv = jnp.stack([jnp.stack([1 - c, -s]), jnp.stack([s, 1 - c])]) / (2 - 2 * c)
    return inv @ rhs


def pose(start, goal, s):
    """Designed box pose ``[3]`` at phase ``s`` in [0, 1].

    Any planar displacement from ``(p0, theta0)`` to ``(pf, thetaf)`` with
    ``D = thetaf - theta0 != 0`` is a rotation by ``D`` about one fixed point, the pole ``c``:
    ``pf - c = R(D) (p0 - c)``, so

        c = (I - R(D))^{-1} (pf - R(D) p0),   (I - R(D))^{-1} = [[1 - cos D, -sin D],
                                                               [sin D, 1 - cos D]] / (2 - 2 cos D).

    Along the design the box turns about ``c`` at the constant rate ``omega = D / T`` (T the
    duration, phase ``s = t / T`` in [0, 1]):

        theta(s) = theta0 + D s,   p(s) = c + R(D s) (p0 - c),
        v = omega J (p - c),       a = -omega^2 (p - c)   (centripetal; alpha = 0).
    """
    c = pole(start, goal)
    a = (goal[2] - start[2]) * s
    return jnp.concatenate([c + rot(a) @ (start[:2] - c), jnp.reshape(start[2] + a, (1,))])


def body_plan(start, goal, duration, box: BoxSpec) -> BodyPlan:
    """The constant body-frame pushing force and contact offset of the design (quasi-static).

    In the box frame the pole ``c_b = R(theta0)^T (c - p0)`` is fixed, so every body-frame
    quantity below is constant along the trajectory. The floor carries the box on its four bottom
    corners ``x_i = (+-hx, +-hy)`` (exactly MuJoCo's box-plane contacts), each loaded with
    ``N = m g / 4``; Coulomb friction opposes each corner's sliding velocity
    ``v_i = omega J (x_i - c_b)``:

        f_i = -mu N v_i / |v_i|,   F_fr = sum_i f_i,   tau_fr = sum_i x_i x f_i.

    Newton-Euler with the pushing force ``F`` applied at ``r_c`` on the box:

        F + F_fr = m a_b = m omega^2 c_b,        r_c x F + tau_fr = I alpha = 0.

    The push acts on the box's +x face, ``r_c = (hx, s_c)``; the torque balance is linear in the
    offset along the face: ``hx F_y - s_c F_x + tau_fr = 0``, so ``s_c = (hx F_y + tau_fr) / F_x``
    (clipped to the face). The contact is unilateral: it can only push, ``F_x < 0`` (into the
    face), and sticks if ``|F_y| <= mu_tip |F_x|``; the plan's force tells both, and the tests
    check them over the tasks' goal ranges. In the world frame ``F_w = R(theta) F``, and
    the tip centre (radius ``r``) tracks ``x_tip = p + R(theta) (hx + r, s_c)`` at velocity
    ``omega J (x_tip - c)``.
    """
    hx, hy = box.half_size
    omega = (goal[2] - start[2]) / duration
    c_b = rot(start[2]).T @ (pole(start, goal) - start[:2])
    corners = jnp.array([[hx, hy], [hx, -hy], [-hx, hy], [-hx, -hy]], jnp.float32)
    v = omega * _perp(corners - c_b)
    normal = box.mass * box.gravity / 4
    f = -box.friction * normal * v / jnp.sqrt(jnp.sum(v**2, axis=-1, keepdims=True) + _EPS_V**2)
    force = box.mass * omega**2 * c_b - jnp.sum(f, axis=0)
    tau_fr = jnp.sum(_cross(corners, f))
    limit = hy - box.tip_radius
    offset = jnp.clip((hx * force[1] + tau_fr) / force[0], -limit, limit)
    return BodyPlan(force=force, offset=offset, pole=c_b, omega=omega)


def desired(start, goal, s, duration, box: BoxSpec, moving) -> Desired:
    """World-frame design at phase ``s``. ``moving`` (1 during the push, 0 after it: a hard or
    smooth gate of ``1 - s``) scales the velocities and the force, so the design rests at the
    goal once the phase saturates."""
    plan = body_plan(start, goal, duration, box)
    p = pose(start, goal, s)
    r = rot(p[2])
    c = pole(start, goal)
    tip = p[:2] + r @ jnp.stack([box.half_size[0] + box.tip_radius, plan.offset])
    w = moving * plan.omega
    twist = jnp.concatenate([w * _perp(p[:2] - c), jnp.reshape(w, (1,))])
    return Desired(pose=p, twist=twist, tip=tip, tip_vel=w * _perp(tip - c), force=moving * (r @ plan.force))
