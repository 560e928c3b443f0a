"""Baseline ``tau_ctl`` of the pusher (seed 000 eq. 2): trajectory planning + position control.

From the phase and the goal in the observation, the design of :mod:`envs.pusher.trajectory`
gives the tip target ``x_d``, its velocity ``v_d`` and the force ``F_d`` the tip should apply
on the box. Task-space PD on ``(x, y, phi)`` (tip centre and tip link heading, which resolves
the arm's redundancy: the tip link points into the pushed face) with ``F_d`` fed forward,
mapped by the Jacobian transpose, plus the bias forces ``qfrc_bias`` from the observation:

    tau_ctl = J(q)^T [kp (x_d - x) + kd (v_d - J_xy qd) + F_d ;
                      kr (phi_d - phi) + dr (omega_d - phi_dot)] + qfrc_bias

The action is ``tau_ctl / TAU_MAX`` clipped to [-1, 1]. The design uses the controller's own
nominal box (mass, friction), not the episode's randomised one. The only switch is the end of
the push (``phase >= 1``), a :func:`rpl_jax.controller.gate`.
"""

from __future__ import annotations

import jax.numpy as jnp

from envs.pusher import kinematics, spec, trajectory
from rpl_jax.controller import Controller, gate

BASELINE_PARAMS = {
    "links": jnp.asarray(spec.LINKS, jnp.float32),
    "tau_max": jnp.asarray(spec.TAU_MAX, jnp.float32),
    "start": jnp.asarray(spec.START, jnp.float32),
    "duration": spec.DURATION,
    "mass": spec.MASS,
    "friction": spec.FRICTION,
    "half_size": jnp.asarray(spec.HALF_SIZE, jnp.float32),
    "tip_radius": spec.TIP_RADIUS,
    "kp": 400.0,    # N/m, tip position stiffness (~20 rad/s with the ~1 kg tip inertia)
    "kd": 40.0,     # N s/m
    "kr": 5.0,      # N m/rad, tip heading stiffness
    "dr": 0.3,      # N m s/rad
    "force_ff": 1.0,  # share of the designed force fed forward
}
# The gains, the feed-forward share and the design's friction estimate; geometry, limits and
# the nominal trajectory stay fixed.
BASELINE_RANGES = {
    "kp": (50.0, 2000.0),
    "kd": (0.0, 200.0),
    "kr": (0.0, 50.0),
    "dr": (0.0, 5.0),
    "force_ff": (0.0, 2.0),
    "friction": (0.05, 1.0),
}


def box_spec(params) -> trajectory.BoxSpec:
    hs = params["half_size"]
    return trajectory.BoxSpec(params["mass"], params["friction"], (hs[0], hs[1]), params["tip_radius"], spec.GRAVITY)


def design(obs, params, differentiable) -> trajectory.Desired:
    """The design at the observation's phase (shared with the task's reward)."""
    phase = obs["observation"][spec.PHASE]
    moving = gate(1.0 - phase, differentiable)
    return trajectory.desired(params["start"], obs["desired_goal"], phase, params["duration"], box_spec(params), moving)


def baseline_torque(obs, params, differentiable):
    """``tau_ctl [3]`` (N m) for one env's goal observation."""
    o = obs["observation"]
    q, qd, bias = o[spec.Q], o[spec.QD], o[spec.BIAS]
    d = design(obs, params, differentiable)
    tip, phi = kinematics.forward(q, params["links"])
    jac = kinematics.jacobian(q, params["links"])
    xd = jac @ qd
    force = params["kp"] * (d.tip - tip) + params["kd"] * (d.tip_vel - xd[:2]) + params["force_ff"] * d.force
    heading_err = d.pose[2] + spec.TIP_HEADING_OFFSET - phi
    heading_err = jnp.arctan2(jnp.sin(heading_err), jnp.cos(heading_err))
    moment = params["kr"] * heading_err + params["dr"] * (d.twist[2] - xd[2])
    return jac.T @ jnp.concatenate([force, jnp.reshape(moment, (1,))]) + bias


def baseline_fn(obs, params, differentiable):
    """Normalised action ``[3]`` in [-1, 1]: ``tau_ctl / TAU_MAX``."""
    return jnp.clip(baseline_torque(obs, params, differentiable) / params["tau_max"], -1.0, 1.0)


def pusher_baseline() -> Controller:
    return Controller("baseline", baseline_fn, dict(BASELINE_PARAMS), dict(BASELINE_RANGES))
