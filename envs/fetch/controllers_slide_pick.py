"""Baseline controllers of FetchSlide (Slap, Friction) and FetchPickAndPlace (Perfect, Sticky):
the Residual Policy Learning report, sections 5.1, 5.2 and appendices B.1, B.2, in the style of
``controllers.py`` (phases blended by products of ``gate``s). Observation indices (one env,
Fetch layout): ``grip = o[0:3]``, ``object = o[3:6]``, finger joint positions ``o[9:11]``."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from envs.controller import Controller, gate
from envs.fetch.base import GRIP_Z_MIN
from envs.fetch.controllers import _to_action

CONTROL_DT = 0.04  # s between actions (20 substeps of 2 ms)
GRAVITY = 9.81
STRIKE_Z_MIN = GRIP_Z_MIN  # the env's lowest grip height


def _norm(x: jax.Array) -> jax.Array:
    """Euclidean norm with a finite gradient at 0."""
    return jnp.sqrt(jnp.sum(x**2) + 1e-12)


def _z(x) -> jax.Array:
    return jnp.reshape(x, (1,))


# ---- FetchSlide ------------------------------------------------------------------------------
# The appendix's impulse model: the puck leaves at the end effector's commanded speed
# (``impact_ratio`` 1). On the gripper matched to Fetch's lag it is near the best value for
# ``slap`` (128 episodes alone: 0.21 success at 1.0, 0.28 at 0.9, 0.10 at 0.8, 0.12 at 1.1);
# the appendix's value is kept and ``impact_ratio`` stays tunable.
IMPACT_RATIO = 1.0


def slide_init_state() -> dict:
    """The slide controllers' state (per env, reset with the episode).

    They are stateful: the appendix plans the strike from the puck's INITIAL position and times
    it from the start of the acceleration, and once the puck moves neither is in the
    observation. ``{"puck0": [3], "latched", "armed", "t", "released"}``: the puck position
    latched on the first call, whether the gripper has reached its start point, the number of
    control steps since, and whether the puck has been struck/released. The state is carried,
    not differentiated; gradients flow through the current step's gates.
    """
    zero = jnp.zeros((), jnp.float32)
    return {"puck0": jnp.zeros((3,), jnp.float32), "latched": zero, "armed": zero, "t": zero, "released": zero}


def _slide_plan(obs, cstate):
    """Latches the initial puck position; returns ``(grip [3], puck [3], puck0 [3], u [2], d)``
    with ``u`` the unit direction from the initial puck position to the goal and ``d`` its
    distance (both in the table plane)."""
    o, goal = obs["observation"], obs["desired_goal"]
    grip, puck = o[0:3], o[3:6]
    puck0 = cstate["latched"] * cstate["puck0"] + (1.0 - cstate["latched"]) * puck
    to_goal = goal[:2] - puck0[:2]
    d = _norm(to_goal)
    return grip, puck, puck0, to_goal / d, d


def _strike_z(puck0, params):
    """Gripper height while striking: the fingers' contact centred on the puck's centre, so
    the push does not tip the puck (the pads rest on the table at ``GRIP_Z_MIN``)."""
    return jnp.maximum(puck0[2] + params["strike_height"], STRIKE_Z_MIN)


def _approach(grip, puck0, start_xy, params, g):
    """Displacement [3] to ``start_xy`` at the striking height without sweeping through the
    puck (rise, travel high, descend, as the push controller), and the gate "at the start"."""
    high_z = puck0[2] + params["approach_height"]
    low_z = _strike_z(puck0, params)
    d_start = _norm(grip[:2] - start_xy)
    w_near = g(params["align_tol"] - d_start)
    w_high = g(grip[2] - (high_z - 0.01))
    k = params["move_gain"]
    descend = k * (jnp.concatenate([start_xy, _z(low_z)]) - grip)
    travel = k * (jnp.concatenate([start_xy, _z(high_z)]) - grip)
    rise = k * (jnp.concatenate([grip[:2], _z(high_z)]) - grip)
    delta = w_near * descend + (1 - w_near) * (w_high * travel + (1 - w_high) * rise)
    at_start = w_near * g(params["align_tol"] - jnp.abs(grip[2] - low_z))
    return delta, at_start


def _latch(old, new):
    """Soft OR of two gates in [0, 1] (a hard latch when both are 0/1)."""
    return 1.0 - (1.0 - old) * (1.0 - new)


def _slide_state(puck0, armed, t, released):
    one = jnp.ones((), jnp.float32)
    return {"puck0": puck0, "latched": one, "armed": armed, "t": t, "released": released}


SLAP_PARAMS = {
    "mu": 0.1,               # estimate of the puck-table friction coefficient
    "disp": 0.05,            # m of constant acceleration before contact (appendix B.1)
    "impact_ratio": IMPACT_RATIO,  # puck launch speed / commanded gripper speed (the appendix: 1)
    "contact_offset": 0.0385,  # m from the grip site to the puck centre at contact (r_puck + pad half depth)
    "strike_height": -0.008,  # m, grip height relative to the puck centre while striking
    "approach_height": 0.05,  # m above the puck while travelling to the start point
    "align_tol": 0.01,       # m: close enough to the start point to begin the strike
    "move_gain": 1.0,        # displacement per step as a share of the error to a waypoint
}


# Validated ranges of the tunable parameters (rpl_jax.controller_params).
_SLIDE_COMMON_RANGES = {"mu": (0.01, 1.0), "impact_ratio": (0.5, 3.0), "contact_offset": (0.02, 0.06),
                        "strike_height": (-0.02, 0.02), "approach_height": (0.02, 0.15),
                        "align_tol": (0.002, 0.05), "move_gain": (0.1, 2.0)}
SLAP_RANGES = {**_SLIDE_COMMON_RANGES, "disp": (0.01, 0.15)}


def slide_slap_fn(obs, params, differentiable, cstate, key):
    """FetchSlideSlap (the Residual Policy Learning report section 5.1.1, appendix B.1).

    The puck must leave at ``v = sqrt(2 mu g d)`` to stop after sliding ``d``; the gripper
    waits ``disp`` behind the contact point on the goal line and accelerates at
    ``a = v^2 / (2 disp)`` (capped at ``v``), commanding per step the trapezoid-rule
    displacement ``(v_{t-1} + v_t) / 2 * dt``. Contact is declared, as in the appendix, once
    the gripper is closer to the goal than the puck initially was; from then on it stands still.
    Returns ``(action [4], cstate)``.
    """
    del key
    g = lambda x: gate(x, differentiable)
    grip, _, puck0, u, d = _slide_plan(obs, cstate)
    goal = obs["desired_goal"]
    v = jnp.sqrt(2.0 * params["mu"] * GRAVITY * d) / params["impact_ratio"]
    accel = v**2 / (2.0 * params["disp"])
    start = puck0[:2] - (params["disp"] + params["contact_offset"]) * u

    approach, at_start = _approach(grip, puck0, start, params, g)
    armed = _latch(cstate["armed"], at_start)
    passed = g(_norm(goal[:2] - puck0[:2]) - _norm(goal[:2] - grip[:2]))
    hit = _latch(cstate["released"], armed * passed)
    t = cstate["t"] + armed
    v_prev = jnp.minimum(accel * jnp.maximum(t - 1.0, 0.0) * CONTROL_DT, v)
    v_now = jnp.minimum(accel * t * CONTROL_DT, v)
    step = 0.5 * (v_prev + v_now) * CONTROL_DT
    strike = jnp.concatenate([step * u, _z(params["move_gain"] * (_strike_z(puck0, params) - grip[2]))])
    delta = (1.0 - hit) * (armed * strike + (1.0 - armed) * approach)
    return _to_action(delta, -1.0), _slide_state(puck0, armed, t, hit)


# ---- FetchSlide, tuned slap -------------------------------------------------------------------
# Two facts of our simulation that the appendix's model misses (benchmarks/RESULTS.md, FetchSlide):
# 1. The puck-table contact uses MuJoCo's pyramidal friction cone (condim 3), whose friction
#    force at sliding speeds sits on a pyramid vertex: it acts along the world axis (x or y)
#    on which the puck moves fastest, with magnitude mu m g, or, once |vx| = |vy|, along the
#    diagonal with mu m g / sqrt(2). A puck launched at (vx, vy), |vx| >= |vy|, therefore
#    stops after X = (vx^2 + vy^2) / (2 mu g), Y = vx vy / (mu g) (and symmetrically for y).
#    Inverting: with A = max(|X|, |Y|), B = min(|X|, |Y|), the launch velocity's components
#    are (sqrt(2 mu g (A + B)) +- sqrt(2 mu g (A - B))) / 2 on the major / minor axis.
# 2. A strike that runs into the puck while moving hits it at a speed that depends on the
#    plan. Striking from rest with the end of the pads' face touching the puck makes the
#    launch a fixed (linear) response to one step's displacement. On the gripper matched to
#    Fetch's lag one step realises 0.61 of its command, so a single strike launches the puck
#    at most ~1 m/s: goals beyond ~0.5 m are out of its reach (0.46 success alone, 1,000 episodes).


def _pyramid_launch(to_goal, mu):
    """Launch velocity [2] that stops the puck at ``to_goal`` [2] under the pyramidal
    friction law (fact 1 above)."""
    ax, ay = jnp.abs(to_goal[0]), jnp.abs(to_goal[1])
    a, b = jnp.maximum(ax, ay), jnp.minimum(ax, ay)
    k = 2.0 * mu * GRAVITY
    plus, minus = jnp.sqrt(k * (a + b) + 1e-12), jnp.sqrt(k * (a - b) + 1e-12)
    major, minor = 0.5 * (plus + minus), 0.5 * (plus - minus)
    x_major = ax >= ay
    vx = jnp.where(x_major, major, minor) * jnp.sign(to_goal[0])
    vy = jnp.where(x_major, minor, major) * jnp.sign(to_goal[1])
    return jnp.stack([vx, vy])


SLAP_TUNED_PARAMS = {
    "mu": 0.1,               # puck-table friction coefficient (the vertex force is mu m g)
    "impact_ratio": 0.8,     # puck launch speed / (strike displacement / dt) striking along x, fitted
    "impact_ratio_y": 0.7,   # the same striking along y, fitted
    "aim_ratio": 1.2,        # launch direction's minor/major axis tangent per commanded one, fitted
    "contact_radius": 0.0385,  # m, puck radius + pad half depth: face-puck centre distance at touch
    "contact_gap": 0.0,      # m left between finger and puck before the strike
    "launch_advance": 0.0,   # m the puck travels while pushed, taken off the planned slide
    "strike_height": 0.006,  # m above the observed puck centre: the pads resting on the table
    "approach_height": 0.05,
    "align_tol": 0.003,
    "move_gain": 1.0,
}
SLAP_TUNED_RANGES = {**_SLIDE_COMMON_RANGES, "impact_ratio_y": (0.3, 3.0), "aim_ratio": (0.3, 1.5), "contact_radius": (0.025, 0.045), "contact_gap": (0.0, 0.01),
                     "launch_advance": (-0.05, 0.05)}
SLAP_TUNED_RANGES.pop("contact_offset")
FINGER_Y = 0.0149  # lateral offset of the end of the pads' flat face (its round end strikes)


def slide_slap_tuned_fn(obs, params, differentiable, cstate, key):
    """FetchSlideSlap with the law fitted to our simulation (the idea of the Residual Policy
    Learning report's appendix B.1: the puck takes the gripper's speed at impact and slides to
    rest under friction).

    The launch velocity ``V`` comes from the pyramidal friction law (``_pyramid_launch``) for
    the distance from the initial puck position to the goal (less ``launch_advance``). The
    gripper goes (high, then down) to the point where one end of the pads' face sits ``contact_gap`` behind
    the puck on the line through its centre along the aim ``e`` (``V`` with its minor-axis
    component divided by ``aim_ratio``; the rest of the face clear of the puck), then strikes with
    ONE step's displacement ``|V| dt / r`` along ``e``, and stands
    still from then on; ``r = impact_ratio e_x^2 + impact_ratio_y e_y^2`` is the
    fitted launch speed per commanded speed. State as ``slap`` (``t`` counts the steps since the gripper reached
    the start point; the strike is step 1). Returns ``(action [4], cstate)``.
    """
    del key
    g = lambda x: gate(x, differentiable)
    grip, _, puck0, u, d = _slide_plan(obs, cstate)
    goal = obs["desired_goal"]
    to_goal = goal[:2] - puck0[:2]
    vel = _pyramid_launch(to_goal * (1.0 - params["launch_advance"] / d), params["mu"])
    speed = _norm(vel)
    # The launch comes out turned towards the nearest world axis (its minor/major tangent
    # ~0.68 of the commanded one): aim the strike away from the axis by the inverse.
    x_major = jnp.abs(vel[0]) >= jnp.abs(vel[1])
    aim = jnp.where(x_major, jnp.stack([vel[0], vel[1] / params["aim_ratio"]]),
                    jnp.stack([vel[0] / params["aim_ratio"], vel[1]]))
    e = aim / _norm(aim)
    side = jnp.where(e[1] >= 0.0, 1.0, -1.0)  # finger on the side of V: the other stays clear
    finger = jnp.stack([jnp.zeros(()), side * FINGER_Y])
    start = puck0[:2] - (params["contact_radius"] + params["contact_gap"]) * e - finger

    approach, at_start = _approach(grip, puck0, start, params, g)
    armed = _latch(cstate["armed"], at_start)
    t = cstate["t"] + armed
    strike_now = armed * g(1.5 - t)
    hit = _latch(cstate["released"], armed * g(t - 1.5))
    # A goal at the latched puck (HER relabels with achieved goals, and before the strike the
    # puck is where it started) leaves no direction: e = 0 and ratio = 0. The floor keeps the
    # step finite (it is then 0); any real direction gives a ratio near impact_ratio (~0.8).
    ratio = jnp.maximum(params["impact_ratio"] * e[0] ** 2 + params["impact_ratio_y"] * e[1] ** 2, 1e-6)
    step = speed * CONTROL_DT / ratio
    strike_xy = step * e + (start - grip[:2])
    strike = jnp.concatenate([strike_xy, _z(params["move_gain"] * (_strike_z(puck0, params) - grip[2]))])
    delta = (1.0 - hit) * (strike_now * strike + (1.0 - armed) * approach)
    return _to_action(delta, -1.0), _slide_state(puck0, armed, t, hit)


FRICTION_PARAMS = {
    "mu": 0.1,               # estimate of the puck-table friction coefficient
    "push_fraction": 0.2,    # d1 / d: share of the distance pushed with the gripper (appendix: 1/5)
    "impact_ratio": IMPACT_RATIO,  # puck speed / commanded gripper speed while pushed (the appendix: 1)
    "contact_offset": 0.0405,  # m from the grip site to the puck centre at the start (2 mm gap)
    "strike_height": -0.008,
    "approach_height": 0.05,
    "align_tol": 0.01,
    "move_gain": 1.0,
}


FRICTION_RANGES = {**_SLIDE_COMMON_RANGES, "push_fraction": (0.05, 0.8)}


def slide_friction_fn(obs, params, differentiable, cstate, key):
    """FetchSlideFriction (the Residual Policy Learning report section 5.1.2, appendix B.2).

    The gripper starts against the puck on the goal line and pushes it with constant
    acceleration ``s'' = d2 mu g / d1`` (``d1 = push_fraction * d``, ``d2 = d - d1``),
    commanding ``ds = s'' t dt`` per step (``t`` the time since the push began), until the
    puck has travelled ``d1`` along the line; then it stands still and lets the puck slide
    the remaining ``d2``. Returns ``(action [4], cstate)``.
    """
    del key
    g = lambda x: gate(x, differentiable)
    grip, puck, puck0, u, d = _slide_plan(obs, cstate)
    d1 = params["push_fraction"] * d
    accel = (d - d1) * params["mu"] * GRAVITY / d1 / params["impact_ratio"]
    start = puck0[:2] - params["contact_offset"] * u

    released = _latch(cstate["released"], g(jnp.dot(puck[:2] - puck0[:2], u) - d1))
    approach, at_start = _approach(grip, puck0, start, params, g)
    armed = _latch(cstate["armed"], at_start)
    t = cstate["t"] + armed
    step = accel * t * CONTROL_DT * CONTROL_DT
    push = jnp.concatenate([step * u, _z(params["move_gain"] * (_strike_z(puck0, params) - grip[2]))])
    delta = (1.0 - released) * (armed * push + (1.0 - armed) * approach)
    return _to_action(delta, -1.0), _slide_state(puck0, armed, t, released)


def slide_slap() -> Controller:
    return Controller("slap", slide_slap_fn, dict(SLAP_PARAMS), dict(SLAP_RANGES), stateful=True,
                      init_state_fn=slide_init_state)


def slide_slap_tuned() -> Controller:
    return Controller("slap_tuned", slide_slap_tuned_fn, dict(SLAP_TUNED_PARAMS), dict(SLAP_TUNED_RANGES),
                      stateful=True, init_state_fn=slide_init_state)


def slide_friction() -> Controller:
    return Controller("friction", slide_friction_fn, dict(FRICTION_PARAMS), dict(FRICTION_RANGES), stateful=True,
                      init_state_fn=slide_init_state)


# ---- FetchPickAndPlace -----------------------------------------------------------------------
PICK_PARAMS = {
    "move_gain": 1.0,        # P gain toward the object / the goal (share of the error per step)
    "hover_height": 0.05,    # m above the object's centre before descending
    "xy_tol": 0.01,          # m: aligned over the object to descend
    "z_tol": 0.01,           # m: low enough to close the fingers
    "held_dist": 0.02,       # m: object this close to the grip site ...
    "held_width": 0.07,      # m: ... with the fingers closer than this counts as held
    "repeat_prob": 0.5,      # Sticky only: probability of repeating the previous action
}


PICK_RANGES = {"move_gain": (0.1, 2.0), "hover_height": (0.01, 0.15), "xy_tol": (0.002, 0.05),
               "z_tol": (0.002, 0.05), "held_dist": (0.005, 0.05), "held_width": (0.02, 0.1),
               "repeat_prob": (0.0, 1.0)}


def pick_perfect_fn(obs, params, differentiable):
    """FetchPickAndPlacePerfect (the Residual Policy Learning report section 5.2.1).

    Phases from the observation (the grasp is not checked beyond "fingers closed around the
    object"): approach above the object with the fingers open (P control); descend onto it;
    close the fingers for one step once within ``z_tol``; then carry, moving the gripper by
    ``move_gain * (goal - object)``, fingers closed.
    """
    o, goal = obs["observation"], obs["desired_goal"]
    grip, obj, fingers = o[0:3], o[3:6], o[9:11]
    g = lambda x: gate(x, differentiable)
    rel = obj - grip
    held = g(params["held_dist"] - _norm(rel)) * g(params["held_width"] - jnp.sum(fingers))
    above = g(params["xy_tol"] - _norm(rel[:2]))
    low = g(params["z_tol"] - jnp.abs(rel[2]))
    w_carry = held
    w_close = (1 - held) * above * low
    w_descend = (1 - held) * above * (1 - low)
    w_approach = (1 - held) * (1 - above)

    k = params["move_gain"]
    hover = obj + jnp.array([0.0, 0.0, 1.0]) * params["hover_height"]
    delta = w_carry * k * (goal - obj) + w_descend * k * rel + w_approach * k * (hover - grip)
    grip_cmd = (w_descend + w_approach) - (w_carry + w_close)
    return _to_action(delta, grip_cmd)


def pick_sticky_init_state() -> dict:
    return {"prev": jnp.zeros((4,), jnp.float32), "has_prev": jnp.zeros((), jnp.float32)}


def pick_sticky_fn(obs, params, differentiable, cstate, key):
    """FetchPickAndPlaceSticky (section 5.2.2): Perfect, but with probability ``repeat_prob``
    (drawn from ``key``) the previous step's action is taken again. State
    ``{"prev": [4], "has_prev"}``; the first step of an episode is always fresh."""
    fresh = pick_perfect_fn(obs, params, differentiable)
    repeat = (jax.random.uniform(key) < params["repeat_prob"]) & (cstate["has_prev"] > 0)
    action = jnp.where(repeat, cstate["prev"], fresh)
    return action, {"prev": action, "has_prev": jnp.ones((), jnp.float32)}


def pick_perfect() -> Controller:
    params = {k: v for k, v in PICK_PARAMS.items() if k != "repeat_prob"}
    return Controller("perfect", pick_perfect_fn, params, {k: PICK_RANGES[k] for k in params})


def pick_sticky() -> Controller:
    return Controller("sticky", pick_sticky_fn, dict(PICK_PARAMS), dict(PICK_RANGES), stateful=True,
                      init_state_fn=pick_sticky_init_state)
