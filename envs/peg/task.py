"""PegInHole: two hands, one holding a peg, the other a panel with a square hole; put the peg
through the hole (after robosuite's TwoArmPegInHole, the Residual Policy Learning report's
section 5.5 and appendix A.3), on MJX; :class:`PegInHole` documents the scene, the
observation, the action, the reward and the success test."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from envs.mjx_quiet import mjx

from envs import mjcf
from envs.env import EnvState
from envs.options import build_config
from envs.peg import geometry as geo
from envs.peg.options import (DISPLACEMENT, HOLE_HAND, PEG_HAND, PEG_IN_HOLE, PEG_LENGTH, ROTATION, WORKSPACE,
                              PegConfig)

OBS_SIZE = 14
ACTION_SIZE = 12
HANDS = ("peg_hand", "hole_hand")


class PegInHole(mjcf.MjxTask):
    """Insert the peg through the panel's hole ("the report": the Residual Policy Learning
    report, appendix A.3; robosuite's TwoArmPegInHole where the report is silent).

    Scene (``assets/peg.xml``). Two floating hands stand for the two arms' end effectors: each
    is a gravity-compensated free body welded to a mocap target, which ``step`` sets to the
    hand's current pose plus the action's change (a pose servo; robosuite's OSC_POSE with delta
    commands). Hand 0 holds a capsule peg (radius 15 mm, 0.26 m long) along its z axis, its base
    at the hand; hand 1 holds a 0.24 m square panel, 40 mm thick, by its lower edge: four boxes
    around a 50 mm square opening centred 0.15 m along the hand's x, the panel's normal along
    the hand's z. Only the peg and the four boxes collide. Nominally the peg points along +x at
    the hole 0.55 m away and the hole's normal points back at it.

    Reset. Each hand starts at its nominal position plus U(-position_noise, position_noise)
    per axis, and its nominal orientation turned by U(0, rotation_noise) rad about a uniformly
    random axis (robosuite starts from fixed arm joint angles plus noise). The peg sits in its
    hand with a grasp error, unobserved: its base shifted by U(-grasp_offset, grasp_offset)
    along each of the hand's x and y, and its axis tilted by U(0, grasp_tilt) rad about a
    random axis across it (``EnvState.info["params"]``, applied to the peg geom's pose in the
    MJX model; robosuite's peg is fixed in the gripper: ``grasp_offset = grasp_tilt = 0``).
    With the defaults (2 cm, 0.1 rad) the offset can exceed the hole's 1 cm clearance.

    Action, 12 floats in [-1, 1]: for hand 0 then hand 1, a position change times 0.05 m and
    an axis-angle rotation change (a rotation vector in the world frame) times 0.5 rad
    (robosuite's OSC_POSE scales; the report's A.3 lists position and axis-angle orientation
    per arm). The target is ``(p + 0.05 a[0:3], exp(0.5 a[3:6]) q)`` from the hand's current
    pose ``(p, q)``, its position kept in a world box.

    Observation, 14 floats (the report's): hand 0's position (3) and quaternion (4, MuJoCo's
    w x y z), hand 1's position (3) and quaternion (4). Not goal-conditioned (the report trains
    it with SAC on the dense reward).

    Success (robosuite's ``_check_success``, which the report quotes), from the peg as it sits
    in its hand: with the peg's centre ``c``, its unit axis ``v`` and the hole's centre ``h``,
    ``perpendicular = |v x (c - h)|`` below ``perpendicular_threshold`` (0.06 m), ``parallel = (h - c) . v`` within
    [``parallel_low``, ``parallel_high``] ([-0.12, 0.14] m) and ``|cos|`` of the angle between
    ``v`` and the panel's normal above ``cos_threshold`` (0.95). The report names the bounds
    the other way round (parallel < 0.06, perpendicular in [-0.12, 0.14]); a perpendicular
    distance is never negative, so the signed range belongs to the parallel one, as in
    robosuite's code. The panel is 40 mm thick so that a peg whose tip rests on its face
    (parallel 0.15 m) fails: success needs the tip 1 cm into the opening.

    Reward (``reward_type``). "dense" (robosuite's shaped reward): ``is_success`` + reaching
    ``1 - tanh(|c - h|)`` + ``1 - tanh(perpendicular)`` + ``1 - tanh(|parallel|)`` + ``|cos|``,
    times ``reward_scale / 5``; "sparse": ``is_success - 1``. Each term is logged in
    ``metrics``. Episodes last ``episode_length`` control steps of 0.05 s (robosuite's 20 Hz)
    and do not terminate early.
    """

    action_size = ACTION_SIZE
    goal_conditioned = False
    relabelable = False

    def __init__(self, **overrides):
        cfg = build_config(PegConfig, PEG_IN_HOLE, overrides)
        super().__init__(cfg, "envs.peg", "peg.xml")
        # dense: (success + four terms in [0, 1]) * scale / 5; sparse: -1 or 0.
        self.reward_bounds = (0.0, cfg.reward_scale) if cfg.reward_type == "dense" else (-1.0, 0.0)
        m = self.mj_model
        self._bodies = jnp.asarray([m.body(n).id for n in HANDS])
        self._peg = m.geom("peg").id
        self._qadr = [int(m.joint(n).qposadr[0]) for n in HANDS]
        self._mocap = jnp.asarray([m.body_mocapid[m.body(n).id] for n in ("peg_target", "hole_target")])
        self.nominal_pos = jnp.asarray([PEG_HAND[0], HOLE_HAND[0]], jnp.float32)
        self.nominal_quat = jnp.asarray([PEG_HAND[1], HOLE_HAND[1]], jnp.float32)
        self._lo, self._hi = (jnp.asarray(b, jnp.float32) for b in WORKSPACE)
        self._data0 = mjx.make_data(self.mjx_model)

    # ---- randomisation -------------------------------------------------------------------
    def sample_poses(self, key: jax.Array) -> tuple:
        """The hands' initial ``(positions [2, 3], quaternions [2, 4])`` (see "Reset")."""
        kp, ka, kr = jax.random.split(key, 3)
        c = self.cfg
        pos = self.nominal_pos + jax.random.uniform(kp, (2, 3), jnp.float32, -c.position_noise, c.position_noise)
        axis = jax.random.normal(ka, (2, 3), jnp.float32)
        axis = axis / geo.norm(axis)[:, None]
        angle = jax.random.uniform(kr, (2, 1), jnp.float32, 0.0, c.rotation_noise)
        turn = jax.vmap(geo.quat_from_rotvec)(axis * angle)
        return pos, jax.vmap(geo.quat_mul)(turn, self.nominal_quat)

    def sample_grasp(self, key: jax.Array) -> dict:
        """The peg's pose in its hand: ``{"offset": [3], "quat": [4]}``, its base's shift across
        the peg and its tilt (see "Reset")."""
        ko, ka, kt = jax.random.split(key, 3)
        c = self.cfg
        offset = jax.random.uniform(ko, (2,), jnp.float32, -c.grasp_offset, c.grasp_offset)
        azimuth = jax.random.uniform(ka, (), jnp.float32, 0.0, 2 * math.pi)
        tilt = jax.random.uniform(kt, (), jnp.float32, 0.0, c.grasp_tilt)
        axis = jnp.stack([jnp.cos(azimuth), jnp.sin(azimuth), 0.0 * tilt])
        return {"offset": jnp.concatenate([offset, jnp.zeros((1,), jnp.float32)]),
                "quat": geo.quat_from_rotvec(tilt * axis)}

    def nominal_grasp(self) -> dict:
        return {"offset": jnp.zeros((3,), jnp.float32), "quat": jnp.array([1.0, 0.0, 0.0, 0.0], jnp.float32)}

    def model_for(self, params: dict) -> mjx.Model:
        """The MJX model with the peg where this episode's grasp (``params``: its ``offset`` and
        ``quat``) puts it in its hand."""
        m, c, grasp = self.mjx_model, self.cfg, params
        if c.grasp_offset == 0.0 and c.grasp_tilt == 0.0:
            return m  # the nominal grasp stays a constant, shared by all envs under vmap
        centre = grasp["offset"] + geo.rotate(grasp["quat"], jnp.array([0.0, 0.0, 0.5 * PEG_LENGTH], jnp.float32))
        return m.replace(geom_pos=m.geom_pos.at[self._peg].set(centre),
                         geom_quat=m.geom_quat.at[self._peg].set(grasp["quat"]))

    # ---- Env API -------------------------------------------------------------------------
    def reset(self, key: jax.Array) -> EnvState:
        kh, kg = jax.random.split(key)
        pos, quat = self.sample_poses(kh)
        return self.state_at(pos, quat, self.sample_grasp(kg))

    def state_at(self, pos: jax.Array, quat: jax.Array, grasp: dict | None = None) -> EnvState:
        """The episode's first state with the hands at ``pos [2, 3]``, ``quat [2, 4]`` at rest
        and the peg at ``grasp`` in its hand (the nominal grasp when None)."""
        grasp = self.nominal_grasp() if grasp is None else grasp
        qpos = self._data0.qpos
        for i, a in enumerate(self._qadr):
            qpos = qpos.at[a:a + 3].set(pos[i]).at[a + 3:a + 7].set(quat[i])
        data = self._data0.replace(qpos=qpos, qvel=jnp.zeros_like(self._data0.qvel),
                                   mocap_pos=self._data0.mocap_pos.at[self._mocap].set(pos),
                                   mocap_quat=self._data0.mocap_quat.at[self._mocap].set(quat))
        # Kinematics only: the observation and the metrics read xpos, xquat and the geoms'
        # poses, and mjx.step recomputes the rest (the reset also sits in every step's
        # auto-reset branch).
        data = mjx.kinematics(self.model_for(grasp), data)
        zero = jnp.zeros((), jnp.float32)
        return EnvState(data=data, obs=self._obs(data), reward=zero, done=zero, truncated=zero,
                        metrics=self._metrics(data), info={"params": grasp})

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        if jnp.shape(action) != (self.action_size,):
            raise ValueError(f"action has shape {jnp.shape(action)}, expected ({self.action_size},)")
        a = jnp.reshape(jnp.clip(action, -1.0, 1.0), (2, 6))
        data = state.data
        pos, quat = data.xpos[self._bodies], data.xquat[self._bodies]
        target_pos = jnp.clip(pos + DISPLACEMENT * a[:, :3], self._lo, self._hi)
        turn = jax.vmap(geo.quat_from_rotvec)(ROTATION * a[:, 3:])
        target_quat = jax.vmap(geo.quat_mul)(turn, quat)
        target_quat = target_quat / geo.norm(target_quat)[:, None]
        data = data.replace(mocap_pos=data.mocap_pos.at[self._mocap].set(target_pos),
                            mocap_quat=data.mocap_quat.at[self._mocap].set(target_quat))
        model = self.model_for(state.info["params"])
        data = jax.lax.fori_loop(0, self.cfg.n_substeps, lambda _, d: mjx.step(model, d), data)
        metrics = self._metrics(data)
        reward = metrics["reward_dense"] if self.cfg.reward_type == "dense" else metrics["is_success"] - 1.0
        zero = jnp.zeros((), jnp.float32)
        return state.replace(data=data, obs=self._obs(data), reward=reward, done=zero, truncated=zero,
                             metrics=metrics)

    # ---- observation, success and reward -------------------------------------------------
    def _obs(self, data: mjx.Data) -> jax.Array:
        pos, quat = data.xpos[self._bodies], data.xquat[self._bodies]
        return jnp.concatenate([pos[0], quat[0], pos[1], quat[1]]).astype(jnp.float32)

    def measures(self, data: mjx.Data) -> tuple:
        """``(parallel, perpendicular, cos, distance)`` of the peg as it sits (see "Success";
        ``distance``: peg centre to hole centre)."""
        axis = data.geom_xmat[self._peg][:, 2]
        base = data.geom_xpos[self._peg] - 0.5 * PEG_LENGTH * axis
        hand = data.xpos[self._bodies[1]], data.xquat[self._bodies[1]]
        centre, normal = geo.hole_frame(*hand)
        parallel, perpendicular, cos = geo.peg_hole_measures(base, axis, centre, normal)
        return parallel, perpendicular, cos, geo.norm(data.geom_xpos[self._peg] - centre)

    def success_of(self, parallel, perpendicular, cos) -> jax.Array:
        c = self.cfg
        ok = ((perpendicular < c.perpendicular_threshold) & (parallel >= c.parallel_low)
              & (parallel <= c.parallel_high) & (cos > c.cos_threshold))
        return jnp.asarray(ok, jnp.float32)

    def _metrics(self, data: mjx.Data) -> dict:
        parallel, perpendicular, cos, distance = self.measures(data)
        success = self.success_of(parallel, perpendicular, cos)
        terms = {"reward_reach": 1.0 - jnp.tanh(distance), "reward_perpendicular": 1.0 - jnp.tanh(perpendicular),
                 "reward_parallel": 1.0 - jnp.tanh(jnp.abs(parallel)), "reward_cos": cos}
        dense = (success + sum(terms.values())) * (self.cfg.reward_scale / 5.0)
        f = lambda x: jnp.asarray(x, jnp.float32)
        return {"is_success": f(success), "parallel": f(parallel), "perpendicular": f(perpendicular), "cos": f(cos),
                "distance": f(distance), **{k: f(v) for k, v in terms.items()}, "reward_dense": f(dense)}

    def observation_spec(self) -> dict[str, tuple[int, ...]]:
        return {"observation": (OBS_SIZE,)}

