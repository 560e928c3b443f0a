"""Baseline ``tau_ctl`` controllers of the pusher (Chen, Dai and Kövecses' pusher paper, eq. 2):
"baseline" (:func:`baseline_torque`) and "feedback" (:func:`feedback_torque`). Both act
``tau_ctl / TAU_MAX`` clipped to [-1, 1], design against their own nominal box (mass, friction;
not the episode's randomised one) and switch only at the end of the push (``phase >= 1``, a
:func:`envs.controller.gate`), so with ``differentiable`` they are smooth (``clip`` and ``wrap``
aside) in the observation and the parameters."""

from __future__ import annotations

import jax.numpy as jnp

from envs.controller import Controller, gate
from envs.pusher import kinematics, spec, trajectory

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
    """``tau_ctl [3]`` (N m) of the "baseline" law for one env's goal observation.

    Trajectory planning + position control (the paper's law, the configs' default). From the
    phase and the goal in the observation, the design of :mod:`envs.pusher.trajectory` gives the
    tip target ``x_d``, its velocity ``v_d`` and the force ``F_d`` the tip should apply on the box.
    Task-space PD on ``(x, y, phi)`` (tip centre and tip link heading, which resolves the arm's
    redundancy: the tip link points into the pushed face) with ``F_d`` fed forward, mapped by the
    Jacobian transpose, plus the bias forces ``qfrc_bias`` from the observation:

        tau_ctl = J(q)^T [kp (x_d - x) + kd (v_d - J_xy qd) + F_d ;
                          kr (phi_d - phi) + dr (omega_d - phi_dot)] + qfrc_bias

    It tracks the design in the world frame, open loop in the box pose.
    """
    d = design(obs, params, differentiable)
    tip, phi, jac, xd = _arm(obs, params)
    force = params["kp"] * (d.tip - tip) + params["kd"] * (d.tip_vel - xd[:2]) + params["force_ff"] * d.force
    moment = params["kr"] * _wrap(d.pose[2] + spec.TIP_HEADING_OFFSET - phi) + params["dr"] * (d.twist[2] - xd[2])
    return _joint_torque(obs, jac, force, moment)


def _wrap(a):
    return jnp.arctan2(jnp.sin(a), jnp.cos(a))


def _arm(obs, params):
    """Tip centre ``[2]``, tip link heading, Jacobian ``J [3, 3]`` and tip twist ``J qd [3]``."""
    o = obs["observation"]
    tip, phi = kinematics.forward(o[spec.Q], params["links"])
    jac = kinematics.jacobian(o[spec.Q], params["links"])
    return tip, phi, jac, jac @ o[spec.QD]


def _joint_torque(obs, jac, force, moment):
    """``J^T [force; moment] + qfrc_bias``: the task-space wrench on the tip as joint torques."""
    return jac.T @ jnp.concatenate([force, jnp.reshape(moment, (1,))]) + obs["observation"][spec.BIAS]


def _normalised(torque_fn):
    """The controller function: ``torque_fn``'s ``tau_ctl / TAU_MAX`` clipped to [-1, 1]."""
    def fn(obs, params, differentiable):
        return jnp.clip(torque_fn(obs, params, differentiable) / params["tau_max"], -1.0, 1.0)
    return fn


baseline_fn = _normalised(baseline_torque)
baseline_fn.__doc__ = """Normalised action ``[3]`` in [-1, 1]: ``tau_ctl / TAU_MAX``."""


def pusher_baseline() -> Controller:
    return Controller("baseline", baseline_fn, dict(BASELINE_PARAMS), dict(BASELINE_RANGES))


# ---- closed-loop baseline ("feedback") ----------------------------------------------------
FEEDBACK_PARAMS = {
    **BASELINE_PARAMS,
    "kd": 11.0,        # N s/m (the baseline's 40 makes the sticking contact fight the lateral terms)
    "kp_face": 220.0,  # N/m, tip stiffness along the face (kp stays the stiffness along its normal)
    "k_th": 3.08,      # m/rad, contact offset per rad of orientation error
    "k_w": 0.31,       # m s/rad, contact offset per rad/s of angular-rate error
    "k_lat": -6.3,     # m/m, contact offset per metre of lateral (along-face) position error
    "k_vlat": -0.56,   # m s/m, contact offset per m/s of lateral velocity error
    "k_steer": 1.23,   # rad/m, orientation reference per metre of lateral position error
}
# The baseline's ranges plus the feedback gains.
FEEDBACK_RANGES = {
    **BASELINE_RANGES,
    "kp_face": (50.0, 4000.0),
    "k_th": (0.0, 10.0),
    "k_w": (0.0, 2.0),
    "k_lat": (-20.0, 5.0),
    "k_vlat": (-5.0, 5.0),
    "k_steer": (-10.0, 10.0),
}


def feedback_torque(obs, params, differentiable):
    """``tau_ctl [3]`` (N m) of the closed-loop "feedback" law for one env.

    The same task-space PD, placed on the ACTUAL box face (the observed pose ``p, theta`` and
    twist ``v, omega``) with the contact offset fed back. With ``R = R(theta)``
    (body x: the pushed face's normal, body y: along the face), the design's pose ``p_d,
    theta_d``, velocity ``v_d`` and its constant body-frame plan (force ``F``, offset ``s_c``,
    rate ``omega_d``; :func:`envs.pusher.trajectory.body_plan`):

        e = R^T (p_d - p),  e_v = R^T (v_d - v)                   box position / velocity error
        e_th = wrap(theta_d + k_steer e_y - theta),  e_w = omega_d - omega
        s = clip(s_c + k_th e_th + k_w e_w + k_lat e_y + k_vlat e_v,y,  |s| <= hy - r_tip)
        x* = p + R (depth, s),  depth = [R^T (x_tip,d - p)]_x      push progress kept from the design
        F_tip = R diag(kp, kp_face) R^T (x* - x) + kd (v_tip,d - J_xy qd) + force_ff R F
        tau_ctl = J^T [F_tip ; kr wrap(theta + pi - phi) + dr (omega - phi_dot)] + qfrc_bias

    Torque balance about the box centre: the push is on the +x face with ``F_x < 0``, torque
    ``hx F_y - s F_x``, so a larger ``s`` turns the box counter-clockwise (``k_th, k_w > 0``).
    The tip sticks to the face (tip-box friction 0.5), so a change of ``s`` acts first as a
    lateral force on the box (the along-face stiffness ``kp_face`` against the face) and moves
    the contact point only once it leaves the friction cone and the tip slides; the lateral
    terms ``k_lat, k_vlat, k_steer`` correct the sideways drift this leaves. The default gains
    come from a search over simulated episodes of both tasks (benchmarks/RESULTS.md); because
    the channels interact through the sticking contact, the signs of the lateral terms are
    empirical rather than derived one by one. After the push (``phase >= 1``) the feed-forward
    and the design's rates are off; the tip holds the design's final depth into the face.
    """
    o = obs["observation"]
    pose, twist = o[spec.POSE], o[spec.TWIST]
    moving = gate(1.0 - o[spec.PHASE], differentiable)
    d = design(obs, params, differentiable)
    plan = trajectory.body_plan(params["start"], obs["desired_goal"], params["duration"], box_spec(params))
    r = trajectory.rot(pose[2])  # the ACTUAL box frame: x the pushed face's normal, y along the face
    err = r.T @ (d.pose[:2] - pose[:2])
    verr = r.T @ (d.twist[:2] - twist[:2])
    e_th = _wrap(d.pose[2] + params["k_steer"] * err[1] - pose[2])
    e_w = moving * plan.omega - twist[2]
    limit = params["half_size"][1] - params["tip_radius"]
    offset = jnp.clip(plan.offset + params["k_th"] * e_th + params["k_w"] * e_w
                      + params["k_lat"] * err[1] + params["k_vlat"] * verr[1], -limit, limit)
    depth = (r.T @ (d.tip - pose[:2]))[0]  # the designed tip's depth along the normal: push progress
    target = pose[:2] + r @ jnp.stack([depth, offset])
    tip, phi, jac, xd = _arm(obs, params)
    pos = r.T @ (target - tip)
    stiff = r @ jnp.stack([params["kp"] * pos[0], params["kp_face"] * pos[1]])
    force = stiff + params["kd"] * (d.tip_vel - xd[:2]) + params["force_ff"] * moving * (r @ plan.force)
    heading_err = _wrap(pose[2] + spec.TIP_HEADING_OFFSET - phi)
    moment = params["kr"] * heading_err + params["dr"] * (twist[2] - xd[2])
    return _joint_torque(obs, jac, force, moment)


feedback_fn = _normalised(feedback_torque)
feedback_fn.__doc__ = """Normalised action ``[3]`` in [-1, 1]: ``tau_ctl / TAU_MAX`` of the closed-loop law."""


def pusher_feedback() -> Controller:
    # The joints outside the task's residual_joints get this law too (PusherConfig.masked_controller).
    return Controller("feedback", feedback_fn, dict(FEEDBACK_PARAMS), dict(FEEDBACK_RANGES),
                      env_overrides={"masked_controller": "feedback"})
