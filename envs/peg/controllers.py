"""PegInHole's baseline controller: the Residual Policy Learning report's appendix B.4
three-keyframe plan, solved in closed form from the first observation, tracked with
interpolated pose commands (B.4's slerp scheme); a pure ``jnp`` function of one env's
observation and its carried state.

Observation indices (``envs.peg.task``): hand 0 (peg) ``o[0:3]``, ``o[3:7]``; hand 1 (panel)
``o[7:10]``, ``o[10:14]``; quaternions (w, x, y, z). Actions per hand: position change / 0.05 m,
world-frame rotation vector / 0.5 rad. Phase switches are ``envs.controller.gate``s with soft
latches, hard by default and sigmoids when the controller is built ``differentiable``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from envs.controller import Controller, gate
from envs.peg import geometry as geo
from envs.peg.options import DISPLACEMENT, HOLE_OFFSET, PEG_LENGTH, ROTATION

PARAMS = {
    "standoff": 0.05,      # m beyond the peg's length that keyframes 1 and 2 keep the peg's base from the hole
    "pos_speed": 0.02,     # m per control step at most, toward keyframes 1 and 2
    "rot_speed": 0.1,      # rad per control step at most, toward every keyframe
    "insert_speed": 0.01,  # m per control step at most, toward keyframe 3 (the insertion)
    "pos_tol": 0.01,       # m: a hand this close to its keyframe position ...
    "rot_tol": 0.05,       # rad: ... and this close to its keyframe orientation has reached it
}
RANGES = {"standoff": (0.0, 0.2), "pos_speed": (0.005, 0.05), "rot_speed": (0.02, 0.5),
          "insert_speed": (0.002, 0.05), "pos_tol": (0.002, 0.05), "rot_tol": (0.01, 0.3)}


def _hole_hand(centre: jax.Array, quat: jax.Array) -> jax.Array:
    """Hand 1's position that puts the hole's centre at ``centre`` with the hand at ``quat``."""
    return centre - geo.rotate(quat, jnp.array([HOLE_OFFSET, 0.0, 0.0], centre.dtype))


def plan_keyframes(obs: jax.Array, standoff: jax.Array) -> jax.Array:
    """The B.4 keyframes from the start pose: ``[3, 2, 7]``, keyframe x hand x (position,
    quaternion), in closed form.

    B.4 minimises the summed displacement of the peg (its base, the hand 0 frame) and of the
    hole (its centre) over the three keyframes, subject to: keyframes 1 and 2 with the peg's
    base more than the peg's length in front of the hole (here by ``standoff`` more); at
    keyframes 2 and 3 the base on the hole's axis and the peg antiparallel to the hole's
    normal; at keyframe 3 the base at half the peg's length (the peg's centre in the hole).
    Rotations cost nothing in B.4; the plan takes the shortest arcs.

    1. Both hands keep their start orientations; the peg's base moves along the hole's normal
       just far enough to stand ``PEG_LENGTH + standoff`` in front of the panel (it stays put
       when it does already, the usual case).
    2. The panel turns about the hole's centre until its normal points at the peg's base and
       the peg turns about its base until it points at the hole's centre: no position moves.
    3. The peg slides along that line until its base is ``PEG_LENGTH / 2`` from the hole.

    Keyframe 3 must be ``PEG_LENGTH / 2`` from the hole and the hole never moves, so the peg's
    base travels at least ``|b_1 - c| - PEG_LENGTH / 2`` from keyframe 1 (``b_1``: its base
    there, ``c``: the hole's centre); the plan travels exactly that, the least any plan can
    when the peg starts in front. Where the peg starts behind the panel's plane, step 1's
    projection is the least motion for keyframe 1 at the start orientations, not the
    least over all orientations.
    """
    base0, axis0 = geo.peg_frame(obs[0:3], obs[3:7])
    centre, normal0 = geo.hole_frame(obs[7:10], obs[10:14])
    need = PEG_LENGTH + standoff
    base1 = base0 + jnp.maximum(0.0, need - jnp.dot(base0 - centre, normal0)) * normal0
    w = (base1 - centre) / geo.norm(base1 - centre)
    peg_quat2 = geo.quat_mul(geo.quat_between(axis0, -w), obs[3:7])
    hole_quat2 = geo.quat_mul(geo.quat_between(normal0, w), obs[10:14])
    hole_pos2 = _hole_hand(centre, hole_quat2)
    base3 = centre + 0.5 * PEG_LENGTH * w
    kf = lambda b, qp, h, qh: jnp.stack([jnp.concatenate([b, qp]), jnp.concatenate([h, qh])])
    return jnp.stack([kf(base1, obs[3:7], obs[7:10], obs[10:14]),
                      kf(base1, peg_quat2, hole_pos2, hole_quat2),
                      kf(base3, peg_quat2, hole_pos2, hole_quat2)])


def plan_cost(obs: jax.Array, keyframes: jax.Array) -> jax.Array:
    """B.4's cost: the summed displacements of the peg's base and the hole's centre from the
    start through the three keyframes."""
    start = jnp.stack([jnp.concatenate([obs[0:3], obs[3:7]]), jnp.concatenate([obs[7:10], obs[10:14]])])
    poses = jnp.concatenate([start[None], keyframes])
    base = poses[:, 0, :3]
    centre = jax.vmap(lambda p: geo.hole_frame(p[:3], p[3:])[0])(poses[:, 1])
    return jnp.sum(geo.norm(jnp.diff(base, axis=0))) + jnp.sum(geo.norm(jnp.diff(centre, axis=0)))


def pose_error(pose: jax.Array, target: jax.Array) -> tuple:
    """``(position error [3], world-frame rotation vector [3])`` from ``pose`` to ``target`` (each
    ``[7]``): B.4's delta rotation ``(q_1)^-1 q_2`` as an axis-angle, its axis in the world frame."""
    q = target[3:] / geo.norm(target[3:])
    return target[:3] - pose[:3], geo.rotvec_from_quat(geo.quat_mul(q, geo.quat_conj(pose[3:])))


def track(pose: jax.Array, target: jax.Array, pos_speed: jax.Array, rot_speed: jax.Array) -> jax.Array:
    """One interpolated pose command ``[6]`` (action units) from ``pose`` toward ``target``: the
    same fraction of the remaining translation and rotation (B.4's slerp, its angle scaled),
    the fraction set so that neither exceeds its speed."""
    dp, dr = pose_error(pose, target)
    frac = jnp.minimum(1.0, jnp.minimum(pos_speed / geo.norm(dp), rot_speed / geo.norm(dr)))
    return jnp.concatenate([frac * dp / DISPLACEMENT, frac * dr / ROTATION])


def _latch(old, new):
    """Soft OR of two gates in [0, 1] (a hard latch when both are 0/1)."""
    return 1.0 - (1.0 - old) * (1.0 - new)


def init_state() -> dict:
    """Per-env state, reset with the episode: the keyframes ``plan`` (planned on the first call,
    ``planned`` latches it) and the latches ``reached1``, ``reached2`` of keyframes 1 and 2."""
    zero = jnp.zeros((), jnp.float32)
    return {"plan": jnp.zeros((3, 2, 7), jnp.float32), "planned": zero, "reached1": zero, "reached2": zero}


def _reached(hands: jax.Array, target: jax.Array, params: dict, g) -> jax.Array:
    """Gate: both hands within ``pos_tol`` and ``rot_tol`` of their ``target`` poses."""
    out = jnp.ones(())
    for i in range(2):
        dp, dr = pose_error(hands[i], target[i])
        out = out * g(params["pos_tol"] - geo.norm(dp)) * g(params["rot_tol"] - geo.norm(dr))
    return out


def keyframe_fn(obs, params, differentiable, cstate, key):
    """The B.4 plan tracked keyframe by keyframe. Returns ``(action [12], cstate)``.

    On the first call the keyframes are planned (:func:`plan_keyframes`) and kept. Each hand
    is commanded toward its pose of the current keyframe (:func:`track`); a keyframe counts
    as reached when both hands are within ``pos_tol`` and ``rot_tol`` of it (latched), and the
    last one is held to the episode's end.
    """
    del key
    g = lambda x: gate(x, differentiable)
    first = 1.0 - cstate["planned"]
    plan = cstate["planned"] * cstate["plan"] + first * plan_keyframes(obs, params["standoff"])
    hands = jnp.stack([obs[0:7], obs[7:14]])
    reached1 = _latch(cstate["reached1"], _reached(hands, plan[0], params, g))
    reached2 = _latch(cstate["reached2"], reached1 * _reached(hands, plan[1], params, g))
    target = (1.0 - reached1) * plan[0] + reached1 * (1.0 - reached2) * plan[1] + reached2 * plan[2]
    speed = (1.0 - reached2) * params["pos_speed"] + reached2 * params["insert_speed"]
    action = jnp.concatenate([track(hands[i], target[i], speed, params["rot_speed"]) for i in range(2)])
    new = {"plan": plan, "planned": jnp.ones(()), "reached1": reached1, "reached2": reached2}
    return jnp.clip(action, -1.0, 1.0), jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float32), new)


def peg_keyframes() -> Controller:
    return Controller("keyframes", keyframe_fn, dict(PARAMS), dict(RANGES), stateful=True, init_state_fn=init_state)
