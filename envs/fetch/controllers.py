"""Baseline controllers for the Fetch-style tasks, pure ``jnp`` functions of one env's obs.

Observation indices follow the Fetch layout (docs/fetch_fidelity.md): with an object,
``grip = o[0:3]``, ``obj = o[3:6]``; for Reach ``grip = o[0:3]``. Phase switches are written
once as products of gates (``envs.controller.gate``): hard steps by default, sigmoids
when the controller is built ``differentiable``, so ``jax.grad`` flows through every phase.
"""

from __future__ import annotations

import jax.numpy as jnp

from envs.controller import Controller, gate
from envs.fetch.options import DISPLACEMENT


def _to_action(delta_xyz, grip_cmd):
    """Displacement in metres -> action in [-1, 1]^4."""
    return jnp.clip(jnp.concatenate([delta_xyz / DISPLACEMENT, jnp.reshape(grip_cmd, (1,))]), -1.0, 1.0)


# ---- FetchReach ----------------------------------------------------------------------------
REACH_PARAMS = {"gain": 1.0}
REACH_RANGES = {"gain": (0.05, 2.0)}


def reach_p_fn(obs, params, differentiable):
    """P-controller: displacement = gain * (goal - grip), saturated at 5 cm."""
    del differentiable  # no phase switch
    grip = obs["observation"][0:3]
    return _to_action(params["gain"] * (obs["desired_goal"] - grip), -1.0)


def reach_p() -> Controller:
    return Controller("p", reach_p_fn, dict(REACH_PARAMS), dict(REACH_RANGES))


# ---- FetchPush -----------------------------------------------------------------------------
PUSH_PARAMS = {
    "push_gain": 0.5,        # displacement per step as a share of the object's distance to goal
    "standoff": 0.05,        # m behind the object's centre, on the goal-object line
    "approach_height": 0.05,  # m above the object's centre while travelling
    "align_tol": 0.01,       # m: close enough to the stand-off point to descend
    "lateral_tol": 0.012,    # m: off the push line by less than this to push
    "move_gain": 1.0,        # displacement per step as a share of the error to a waypoint
}
PUSH_RANGES = {
    "push_gain": (0.05, 2.0),
    "standoff": (0.02, 0.1),
    "approach_height": (0.02, 0.15),
    "align_tol": (0.002, 0.05),
    "lateral_tol": (0.002, 0.05),
    "move_gain": (0.1, 2.0),
}


def push_imperfect_fn(obs, params, differentiable):
    """FetchPushImperfect (the Residual Policy Learning report section 5.3.1).

    Phases, chosen from the observation alone (no memory):
      push     gripper behind the object on the goal line and low: displace it by
               ``push_gain * (goal - object)`` (proportional to the distance remaining);
      descend  above the stand-off point: go down to the object's height;
      travel   high: fly to above the stand-off point;
      rise     otherwise: go up first, so the gripper never sweeps through the object.
    Imperfect by design: it never corrects the object's rotation or slip while pushing.
    """
    o, goal = obs["observation"], obs["desired_goal"]
    grip, obj = o[0:3], o[3:6]
    to_goal = goal[:2] - obj[:2]
    u = to_goal / jnp.sqrt(jnp.sum(to_goal**2) + 1e-8)
    rel = grip[:2] - obj[:2]
    along = jnp.dot(rel, u)                       # < 0 behind the object
    lateral = jnp.abs(u[0] * rel[1] - u[1] * rel[0])
    behind_xy = obj[:2] - params["standoff"] * u
    d_behind = jnp.sqrt(jnp.sum((grip[:2] - behind_xy) ** 2) + 1e-12)
    high_z = obj[2] + params["approach_height"]

    g = lambda x: gate(x, differentiable)
    w_push = g(-along - 0.02) * g(params["lateral_tol"] - lateral) * g(obj[2] + 0.02 - grip[2])
    w_near = g(params["align_tol"] - d_behind)
    w_high = g(grip[2] - (high_z - 0.01))
    w_descend = (1 - w_push) * w_near
    w_travel = (1 - w_push) * (1 - w_near) * w_high
    w_rise = (1 - w_push) * (1 - w_near) * (1 - w_high)

    k = params["move_gain"]
    push = jnp.concatenate([params["push_gain"] * to_goal, jnp.reshape(obj[2] - grip[2], (1,))])
    descend = k * (jnp.concatenate([behind_xy, obj[2:3]]) - grip)
    travel = k * (jnp.concatenate([behind_xy, jnp.reshape(high_z, (1,))]) - grip)
    rise = k * (jnp.concatenate([grip[:2], jnp.reshape(high_z, (1,))]) - grip)
    delta = w_push * push + w_descend * descend + w_travel * travel + w_rise * rise
    return _to_action(delta, -1.0)


def push_imperfect() -> Controller:
    return Controller("imperfect", push_imperfect_fn, dict(PUSH_PARAMS), dict(PUSH_RANGES))


def push_slippery() -> Controller:
    """FetchPushSlippery (section 5.3.2): the same controller on a 0.1-friction table."""
    return Controller("slippery", push_imperfect_fn, dict(PUSH_PARAMS), dict(PUSH_RANGES),
                      env_overrides={"friction_range": (0.1, 0.1)})
