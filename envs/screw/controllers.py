"""Baseline axial-torque laws for the screw-cap tasks, pure ``jnp`` functions of one env's obs.

Observation layout (``envs.screw.task``): ``o = [h (3), p (3), omega, broken]``; goals are
``achieved_goal = [progress]`` and ``desired_goal = [goal]`` in metres along the turning
direction. Actions are ``tau_z / tau_max`` in [-1, 1]; ``direction`` (+1 unscrew, -1 screw
in) is a parameter, so one law serves both tasks.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from envs.controller import Controller

CONSTANT_PARAMS = {
    "torque": 0.7,      # |a|: 1.05 N m at tau_max 1.5, above the default breakaway range
    "direction": 1.0,
}
# ``direction`` selects the task (a sign), so it is not tunable.
CONSTANT_RANGES = {"torque": (0.0, 1.0)}

PD_PARAMS = {
    "breakaway": 0.8,   # |a| while the cap is sealed (1.2 N m)
    "kp": 3.0,          # |a| per unit of remaining progress fraction
    "kd": 0.02,         # |a| per rad/s of turning speed
    "margin": 0.1,      # aim this fraction of the goal past it, so success is reached, not approached
    "direction": 1.0,
}
PD_RANGES = {"breakaway": (0.0, 1.0), "kp": (0.0, 20.0), "kd": (0.0, 0.5), "margin": (0.0, 0.5)}


def saturate(x: jax.Array, differentiable: bool, sharpness: float = 50.0) -> jax.Array:
    """``clip(x, -1, 1)``, or its softplus smoothing (within log(2)/sharpness of it)."""
    if differentiable:
        return (jax.nn.softplus(sharpness * (x + 1.0)) - jax.nn.softplus(sharpness * (x - 1.0))) / sharpness - 1.0
    return jnp.clip(x, -1.0, 1.0)


def constant_fn(obs, params, differentiable):
    """``a = direction * torque``, whatever the state. ``[1]``."""
    del obs
    return saturate(jnp.reshape(params["direction"] * params["torque"], (1,)), differentiable)


def pd_fn(obs, params, differentiable):
    """PD on progress: break the seal at a fixed torque, then ease off as the goal nears.

    ``u = kp * (1 + margin - progress / goal) - kd * omega_dir`` once broken free (omega_dir,
    the speed in the turning direction, is the progress rate up to the unknown pitch), the
    fixed ``breakaway`` level while sealed (``broken`` is a 0/1 observation, so the switch is
    a product, smooth in the parameters). ``[1]``.
    """
    o = obs["observation"]
    omega, broken = o[6], o[7]
    direction = params["direction"]
    frac = obs["achieved_goal"][0] / jnp.maximum(obs["desired_goal"][0], 1e-9)
    pd = params["kp"] * (1.0 + params["margin"] - frac) - params["kd"] * direction * omega
    u = broken * pd + (1.0 - broken) * params["breakaway"]
    return saturate(jnp.reshape(direction * u, (1,)), differentiable)


def unscrew_constant() -> Controller:
    return Controller("constant", constant_fn, dict(CONSTANT_PARAMS), dict(CONSTANT_RANGES))


def unscrew_pd() -> Controller:
    return Controller("pd", pd_fn, dict(PD_PARAMS), dict(PD_RANGES))


def tighten_constant() -> Controller:
    return Controller("constant", constant_fn, dict(CONSTANT_PARAMS, direction=-1.0), dict(CONSTANT_RANGES))


def tighten_pd() -> Controller:
    return Controller("pd", pd_fn, dict(PD_PARAMS, direction=-1.0), dict(PD_RANGES))
