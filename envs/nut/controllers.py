"""NutAssembly's baseline controller: the Residual Policy Learning report's appendix B.3 state
machine, a pure ``jnp`` function of one env's observation and its carried state.

Observation indices (``envs.nut.task``): ``grip = o[0:3]``, ``grip_quat = o[3:7]``,
``nut = o[7:10]``, ``nut_quat = o[10:14]``, finger openings ``o[14:16]``; quaternions are
(w, x, y, z). Actions: ``[dx, dy, dz]`` / 0.05 m, an axis-angle change / 0.5 rad, grip (+1
closed). Phase switches are products of ``envs.controller.gate``s and soft latches, hard by
default and sigmoids when the controller is built ``differentiable``.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from envs.controller import Controller, gate
from envs.nut.options import TABLE_Z

SYMMETRY = 2 * math.pi / 8  # the octagon's: a grasp across two flats repeats every 45 degrees

PARAMS = {
    "xy_gain": 20.0,       # action per m of x-y error (B.3: 20; 20 * 0.05 m corrects the whole error)
    "xy_tol": 0.01,        # m: x-y aligned over the nut (B.3)
    "yaw_gain": 0.2,       # action per rad of yaw error (B.3)
    "yaw_tol": 0.1,        # axis-angle distance below which gripper and nut are aligned (B.3)
    "z_tol": 0.01,         # m: the grip this close above the nut's centre closes the fingers (B.3)
    "grasp_steps": 0.0,    # control steps held still while the fingers close (B.3 lifts at once)
    "lift_height": 0.1,    # m above the table to lift to before moving (B.3)
    "goal_gain": 20.0,     # action per m of nut-peg x-y error while carrying (B.3)
    "release_tol": 0.0225,  # m: the nut this close to the peg in x-y is let go (B.3)
}
RANGES = {"xy_gain": (1.0, 40.0), "xy_tol": (0.002, 0.03), "yaw_gain": (0.02, 2.0), "yaw_tol": (0.01, 0.4),
          "z_tol": (0.002, 0.03), "grasp_steps": (0.0, 10.0), "lift_height": (0.07, 0.2),
          "goal_gain": (1.0, 40.0), "release_tol": (0.002, 0.03)}


def _norm(x: jax.Array) -> jax.Array:
    """Euclidean norm with a finite gradient at 0."""
    return jnp.sqrt(jnp.sum(x**2) + 1e-12)


def quat_conj(q: jax.Array) -> jax.Array:
    return q * jnp.array([1.0, -1.0, -1.0, -1.0], q.dtype)


def quat_mul(a: jax.Array, b: jax.Array) -> jax.Array:
    """Hamilton product of (w, x, y, z) quaternions."""
    aw, av, bw, bv = a[0], a[1:], b[0], b[1:]
    return jnp.concatenate([jnp.reshape(aw * bw - jnp.dot(av, bv), (1,)), aw * bv + bw * av + jnp.cross(av, bv)])


def quat_to_axis_angle(q: jax.Array) -> jax.Array:
    """Rotation vector (axis times angle in [0, pi]) of a unit quaternion."""
    q = jnp.where(q[0] < 0, -q, q)
    s = _norm(q[1:])
    return 2.0 * jnp.arctan2(s, q[0]) * q[1:] / s


def yaw_of(q: jax.Array) -> jax.Array:
    """Rotation about world z of a (w, x, y, z) quaternion, in (-pi, pi]."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def wrap(x: jax.Array, period: float) -> jax.Array:
    """``x`` modulo ``period``, in [-period / 2, period / 2)."""
    return jnp.mod(x + 0.5 * period, period) - 0.5 * period


def _latch(old, new):
    """Soft OR of two gates in [0, 1] (a hard latch when both are 0/1)."""
    return 1.0 - (1.0 - old) * (1.0 - new)


def init_state() -> dict:
    """Per-env state, reset with the episode: the initial gripper quaternion ``q0`` (latched on
    the first call: B.3 measures the gripper's rotation relative to it), the latches
    ``aligned``, ``closed``, ``lifted``, ``released``, and ``t_closed``, the control steps since
    the fingers were commanded shut."""
    zero = jnp.zeros((), jnp.float32)
    return {"q0": jnp.array([1.0, 0.0, 0.0, 0.0], jnp.float32), "latched": zero, "aligned": zero,
            "closed": zero, "t_closed": zero, "lifted": zero, "released": zero}


def alignment(obs: dict, q0: jax.Array) -> tuple:
    """``(yaw error, axis-angle distance)`` of B.3: the gripper's rotation since the start,
    ``q0^-1 q`` as an axis-angle vector, against the nut's rotation about z (relative to the
    same start) taken modulo 2 pi / 8 to the nearest grasp across two flats."""
    o = obs["observation"]
    rel = quat_to_axis_angle(quat_mul(quat_conj(q0), o[3:7]))
    nut_yaw = yaw_of(o[10:14]) - yaw_of(q0)
    err = wrap(nut_yaw - rel[2], SYMMETRY)
    target = jnp.stack([0.0 * err, 0.0 * err, rel[2] + err])
    return err, _norm(rel - target)


def state_machine_fn(obs, params, differentiable, cstate, key):
    """The B.3 state machine. Returns ``(action [7], cstate)``.

    1. Align (fingers open, height held): move x-y toward the nut with ``xy_gain`` and turn
       with ``yaw_gain`` times the yaw error (modulo 2 pi / 8) until the x-y distance is below
       ``xy_tol`` and the axis-angle distance below ``yaw_tol`` (latched: ``aligned``).
    2. Lower as fast as possible (dz = -1, x-y and yaw still tracked) until the grip is
       within ``z_tol`` of the nut's centre height; then close the fingers (latched: ``closed``).
    3. Hold still ``grasp_steps`` steps while the fingers close, then lift as fast as possible
       (dz = +1) to ``lift_height`` above the table (latched: ``lifted``).
    4. Carry: x-y toward the peg with ``goal_gain`` times the nut-peg error, height held,
       until the nut is within ``release_tol`` of the peg in x-y; then open (latched:
       ``released``) and stay.
    """
    del key
    g = lambda x: gate(x, differentiable)
    o, goal = obs["observation"], obs["desired_goal"]
    grip, nut = o[0:3], o[7:10]
    q0 = cstate["latched"] * cstate["q0"] + (1.0 - cstate["latched"]) * o[3:7]
    yaw_err, yaw_dist = alignment(obs, q0)

    aligned = _latch(cstate["aligned"],
                     g(params["xy_tol"] - _norm(nut[:2] - grip[:2])) * g(params["yaw_tol"] - yaw_dist))
    closed = _latch(cstate["closed"], aligned * g(params["z_tol"] - (grip[2] - nut[2])))
    t_closed = cstate["t_closed"] + closed
    holding = closed * g(params["grasp_steps"] + 0.5 - t_closed)
    lift_z = TABLE_Z + params["lift_height"]
    lifted = _latch(cstate["lifted"], closed * (1.0 - holding) * g(grip[2] - lift_z))
    released = _latch(cstate["released"], lifted * g(params["release_tol"] - _norm(nut[:2] - goal[:2])))

    one, zero = jnp.ones(()), jnp.zeros(())
    track = jnp.concatenate([params["xy_gain"] * (nut[:2] - grip[:2]), zero[None]])  # action units
    lower = jnp.concatenate([track[:2], -one[None]])
    rise = jnp.stack([zero, zero, one])
    carry = jnp.concatenate([params["goal_gain"] * (goal[:2] - nut[:2]),
                             (params["xy_gain"] * (lift_z - grip[2]))[None]])
    pre_grasp = 1.0 - closed
    lifting = closed * (1.0 - holding) * (1.0 - lifted)
    move = (pre_grasp * ((1.0 - aligned) * track + aligned * lower)
            + lifting * rise + lifted * (1.0 - released) * carry)
    turn = pre_grasp * params["yaw_gain"] * yaw_err
    grip_cmd = 2.0 * closed * (1.0 - released) - 1.0
    action = jnp.clip(jnp.concatenate([move, jnp.stack([zero, zero, turn, grip_cmd])]), -1.0, 1.0)
    new = {"q0": q0, "latched": one, "aligned": aligned, "closed": closed, "t_closed": t_closed,
           "lifted": lifted, "released": released}
    return action, jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float32), new)


def nut_state_machine() -> Controller:
    return Controller("state_machine", state_machine_fn, dict(PARAMS), dict(RANGES), stateful=True,
                      init_state_fn=init_state)

