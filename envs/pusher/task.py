"""PusherPolicy1 / PusherPolicy2: a planar three-link arm pushes a box along a design (Chen, Dai
and Kövecses' pusher paper), on MJX; :class:`PusherTask` documents the physics and the MDP."""

from __future__ import annotations

import copy

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from envs.mjx_quiet import mjx
from mujoco.mjx._src import support  # contact_force: no public MJX equivalent yet

from envs import mjcf
from envs.env import EnvState
from envs.options import build_config
from envs.pusher import kinematics, spec, trajectory
from envs.pusher.options import _REGISTRY_NAME, POLICY1, POLICY2, PusherConfig, _registry


def _check_spec(m: mujoco.MjModel) -> None:
    """The controller's nominal model (``spec``) must be the simulated one."""
    found = {
        "LINKS": (m.body("link2").pos[0], m.body("link3").pos[0], m.geom("tip").pos[0]),
        "TAU_MAX": tuple(m.actuator_gear[:3, 0]),
        "HALF_SIZE": tuple(m.geom("object").size[:2]),
        "TIP_RADIUS": m.geom("tip").size[0],
        "MASS": m.body("object").mass[0],
        "START": (*m.body("object").pos[:2], 0.0),
    }
    for name, value in found.items():
        if not np.allclose(value, getattr(spec, name), atol=1e-6):
            raise ValueError(f"pusher.xml disagrees with spec.{name}: {value} vs {getattr(spec, name)}")


def _box_invweights(m: mujoco.MjModel, body: int, dofs: np.ndarray, mass: float) -> np.ndarray:
    """``[body_invweight0 (2), dof_invweight0 of dofs]`` that mj_setConst gives the box at
    ``mass`` (its inertia scaled with it)."""
    mm = copy.deepcopy(m)
    mm.body_inertia[body] = m.body_inertia[body] * mass / m.body_mass[body]
    mm.body_mass[body] = mass
    mujoco.mj_setConst(mm, mujoco.MjData(mm))
    return np.concatenate([mm.body_invweight0[body], mm.dof_invweight0[dofs]])


def _rest_height(m: mujoco.MjModel) -> float:
    """Slide-z position of the box resting on the floor (the soft contact's penetration)."""
    d = mujoco.MjData(m)
    for _ in range(int(1.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    return float(d.qpos[m.joint("obj_z").qposadr[0]])


def translation_error_pct(achieved, desired, start):
    """``100 |p - p_f| / |p_f - p_0|`` over leading axes ``[..., 3] -> [...]``."""
    travel = jnp.linalg.norm(desired[..., :2] - start[:2], axis=-1)
    return 100.0 * jnp.linalg.norm(achieved[..., :2] - desired[..., :2], axis=-1) / jnp.maximum(travel, 1e-6)


def rotation_error_pct(achieved, desired, start):
    """``100 |theta - theta_f| / |theta_f - theta_0|`` over leading axes ``[..., 3] -> [...]``."""
    turn = jnp.abs(desired[..., 2] - start[2])
    return 100.0 * jnp.abs(achieved[..., 2] - desired[..., 2]) / jnp.maximum(turn, 1e-6)


class PusherTask(mjcf.MjxTask):
    r"""Shared pusher machinery ("the paper": Chen, Dai and Kövecses' pusher paper); subclasses set
    ``DEFAULTS`` (final pose and angle range).

    **Physics** (``assets/pusher.xml``). Three revolute joints with torque motors
    ``tau = TAU_MAX * ctrl``; a box on the floor (slide x, slide y, hinge z, plus slide z so the
    floor carries its weight); a sphere tip; explicit contact pairs tip-box and box-floor, both
    frictional (condim 3, elliptic cones). MuJoCo's constraint solver stands in for the LCP of
    the paper's eq. (1). Per physics step ``h`` it solves, for the contact forces, the convex problem

        min_{v+}  1/2 (v+ - v_s)^T M (v+ - v_s) + soft-constraint cost,   v_s = v + h M^{-1} (Q_a - c),

    whose optimality conditions are eq. (1) with regularised complementarity:

    ============  ==========================================================================
    eq. (1)       MuJoCo / MJX
    ============  ==========================================================================
    M             joint-space inertia ``M(q)`` of the arm and the box together (7 dofs)
    c             bias forces ``qfrc_bias`` (Coriolis, centrifugal; gravity loads only slide z)
    Q_a           ``qfrc_actuator = TAU_MAX * ctrl`` on the three joints (tau1, tau2, tau3)
    A             contact Jacobian ``efc_J``: rows of each contact's normal and two tangents
    lambda_n      normal rows of ``efc_force`` (>= 0: unilateral)
    lambda_t      tangential rows, inside the elliptic cone ``|lambda_t| <= mu lambda_n``
    w = A v+      constraint velocities; complementarity ``w_n lambda_n = 0`` is softened by
                  ``solref`` / ``solimp`` (a spring-damper of time constant 0.02 s tip-box,
                  0.1 s box-floor), so contacts penetrate slightly and sliding contacts separate
                  at a small rate (see the XML note)
    mu            ``pair friction``: 0.5 tip-box, 0.3 box-floor (randomisable)
    h             ``opt.timestep`` = 2 ms (semi-implicit Euler), 5 substeps per control step
    ============  ==========================================================================

    **Control step** 10 ms (5 x 2 ms): the reward tracks contact forces whose tip-box dynamics
    have a 20 ms time constant, so a slower control step could not regulate them; 500 steps make
    the paper's episode and the design's 5 s duration (box speed ~ 9 cm/s, quasi-static: m a is
    under 0.5% of the floor friction).

    **MDP.** Action ``[3]`` in [-1, 1]: normalised torques of all three joints
    (``tau_ctl / TAU_MAX`` plus the residual, the paper's eq. 2). ``residual_joints`` selects the
    joints the policy may change: on the others the task replaces the action by the controller's
    own (``masked_controller``: the baseline, or the feedback law when the residual sits on it,
    with default parameters), i.e. the residual there is masked to zero. Observation ``[18]``
    (layout in :mod:`envs.pusher.spec`): joint angles, velocities and bias forces, box pose and
    velocity, the tip's contact force on the box (world frame, mean over the step's substeps)
    and the phase ``t / push_duration``. Goal form: ``achieved_goal`` = box pose
    ``(x, y, theta)``, ``desired_goal`` = final pose.

    **Reward** (``reward_type``): "force" is the paper's, ``-|lambda - F_d|`` (N) per step with
    ``F_d`` the designed force (:mod:`envs.pusher.trajectory`, for the ranges' midpoint mass and
    friction) and ``lambda`` the measured contact force; it is not a function of the goals, so
    train it with ``train.her.strategy: none``. The goal forms work with HER: "sparse" ``-(not
    success)``, "dense" ``-|achieved - desired|``. Success: final translation AND rotation errors
    under ``success_threshold`` percent.

    **Metrics** per step: ``translation_error_pct = 100 |p - p_f| / |p_f - p_0|``,
    ``rotation_error_pct = 100 |theta - theta_f| / |theta_f - theta_0|`` (their value at the last
    step is the paper's final error), ``force_error`` (N), ``mean_force_error`` (episode mean so
    far), ``is_success``.

    **Reset.** The box rests at the start pose; the arm starts at rest with its tip touching the
    designed contact point (inverse kinematics, :meth:`PusherTask.home_pose`).

    **Randomisation** (reset key): the final angle, uniform in ``final_angle_range`` (degrees);
    box mass and box-floor friction uniform in their ranges (degenerate by default), applied by
    replacing MJX model fields.
    """

    DEFAULTS: dict = {}
    action_size = 3
    goal_conditioned = True

    def __init__(self, **overrides):
        cfg = build_config(PusherConfig, self.DEFAULTS, overrides)
        super().__init__(cfg, "envs.pusher", "pusher.xml")
        m = self.mj_model
        _check_spec(m)
        self._arm_q = np.array([m.joint(f"joint{i}").qposadr[0] for i in (1, 2, 3)])
        self._arm_v = np.array([m.joint(f"joint{i}").dofadr[0] for i in (1, 2, 3)])
        box = ("obj_x", "obj_y", "obj_yaw")
        self._box_q = np.array([m.joint(n).qposadr[0] for n in box])
        self._box_v = np.array([m.joint(n).dofadr[0] for n in box])
        self._box_z = int(m.joint("obj_z").qposadr[0])
        self._box_body = m.body("object").id
        self._tip_geom, self._box_geom = m.geom("tip").id, m.geom("object").id
        self._floor_pair = m.pair("object_floor").id
        self._inertia_per_mass = jnp.asarray(m.body_inertia[self._box_body] / m.body_mass[self._box_body], jnp.float32)
        # mj_setConst's inverse weights of the box (MJX scales the contacts' softness by them).
        # Its slide and hinge dofs are decoupled, so each weight is 1 / (a mass + b) (the
        # armature is b's share): fitted exactly from mj_setConst at two masses.
        b = self._box_body
        self._box_dofs = np.arange(m.body_dofadr[b], m.body_dofadr[b] + m.body_dofnum[b])
        mass0 = float(m.body_mass[b])
        w1, w2 = (_box_invweights(m, b, self._box_dofs, k * mass0) for k in (1.0, 2.0))
        self._invweight_slope = (1.0 / w2 - 1.0 / w1) / mass0
        self._invweight_offset = 1.0 / w1 - self._invweight_slope * mass0
        self._rest_z = _rest_height(m)
        self.start = jnp.asarray(spec.START, jnp.float32)
        mid = lambda r: 0.5 * (r[0] + r[1])  # noqa: E731
        self.design_box = trajectory.BoxSpec(
            mid(cfg.mass_range), mid(cfg.friction_range), spec.HALF_SIZE, spec.TIP_RADIUS, spec.GRAVITY
        )
        # The controllers design against the task's push duration (envs.make_with_controller).
        self.controller_params = {"duration": cfg.push_duration}
        self.residual_mask = np.isin(np.arange(3), cfg.residual_joints)
        self._baseline = (None if self.residual_mask.all()
                          else _registry().make_controller(_REGISTRY_NAME, cfg.masked_controller).following(self))
        self._data0 = mjx.make_data(self.mjx_model)
        self._ncon = len(self._data0._impl.contact.efc_address)

    # ---- randomisation -------------------------------------------------------------------
    def _sample_params(self, key: jax.Array) -> dict:
        km, kf = jax.random.split(key)
        u = lambda k, r: jax.random.uniform(k, (), jnp.float32, r[0], r[1])  # noqa: E731
        return {"mass": u(km, self.cfg.mass_range), "friction": u(kf, self.cfg.friction_range)}

    def model_for(self, params: dict) -> mjx.Model:
        """The MJX model with this episode's mass and floor friction."""
        c, m = self.cfg, self.mjx_model
        # Degenerate ranges stay Python constants, so under vmap the fields stay shared.
        mass = c.mass_range[0] if c.mass_range[0] == c.mass_range[1] else params["mass"]
        fric = c.friction_range[0] if c.friction_range[0] == c.friction_range[1] else params["friction"]
        b, p = self._box_body, self._floor_pair
        # A constant mass is worked in float64, as mj_setConst: the nominal box keeps the model's values.
        w = 1.0 / (self._invweight_slope * mass + self._invweight_offset)
        nb = len(m.body_invweight0[b])
        return m.replace(
            body_invweight0=m.body_invweight0.at[b].set(w[:nb]),
            dof_invweight0=m.dof_invweight0.at[self._box_dofs].set(w[nb:]),
            pair_friction=m.pair_friction.at[p, 0].set(fric).at[p, 1].set(fric),
            body_mass=m.body_mass.at[b].set(mass),
            body_inertia=m.body_inertia.at[b].set(self._inertia_per_mass * mass),
        )

    # ---- design and measurement ----------------------------------------------------------
    def design(self, goal: jax.Array, step: jax.Array) -> trajectory.Desired:
        """The design during control step ``step`` (hard end-of-push switch)."""
        phase = step * self.dt / self.cfg.push_duration
        moving = (phase < 1.0).astype(jnp.float32)
        return trajectory.desired(self.start, goal, jnp.minimum(phase, 1.0), self.cfg.push_duration,
                                  self.design_box, moving)

    def home_pose(self, goal: jax.Array) -> jax.Array:
        """Initial joint angles ``[3]``: the tip on the designed contact point, heading into the face."""
        tip = self.design(goal, jnp.zeros((), jnp.int32)).tip
        return kinematics.inverse(tip, self.start[2] + spec.TIP_HEADING_OFFSET,
                                  jnp.asarray(spec.LINKS, jnp.float32), spec.ELBOW)

    def _tip_force(self, model: mjx.Model, data: mjx.Data) -> jax.Array:
        """World-frame force ``[2]`` of the tip on the box (the pair's geom2)."""
        c = data._impl.contact
        total = jnp.zeros(2, jnp.float32)
        for i in range(self._ncon):
            match = (c.geom1[i] == self._tip_geom) & (c.geom2[i] == self._box_geom)
            total = total + jnp.where(match, support.contact_force(model, data, i, True)[:2], 0.0)
        return total

    def _obs(self, data: mjx.Data, goal: jax.Array, step: jax.Array, force: jax.Array) -> dict:
        q = data.qpos[self._box_q]
        pose = jnp.concatenate([self.start[:2] + q[:2], q[2:3]])  # the XML body sits at START
        phase = jnp.minimum(step * self.dt / self.cfg.push_duration, 1.0)
        observation = jnp.concatenate([
            data.qpos[self._arm_q], data.qvel[self._arm_v], data.qfrc_bias[self._arm_v],
            pose, data.qvel[self._box_v], force, jnp.reshape(phase, (1,)),
        ])
        return {
            "observation": observation.astype(jnp.float32),
            "achieved_goal": pose.astype(jnp.float32),
            "desired_goal": goal.astype(jnp.float32),
        }

    def _metrics(self, obs: dict, force_error: jax.Array, mean_force_error: jax.Array) -> dict:
        ag, dg = obs["achieved_goal"], obs["desired_goal"]
        return {
            "is_success": self.is_success(ag, dg),
            "translation_error_pct": translation_error_pct(ag, dg, self.start),
            "rotation_error_pct": rotation_error_pct(ag, dg, self.start),
            "force_error": force_error,
            "mean_force_error": mean_force_error,
        }

    def applied_action(self, obs: dict, action: jax.Array) -> jax.Array:
        """The ctrl ``[3]`` applied for ``action``: clipped, and the ``masked_controller``'s own
        action on the joints outside ``residual_joints`` (there the residual is masked to zero)."""
        a = jnp.clip(action, -1.0, 1.0)
        if self._baseline is None:
            return a
        return jnp.where(self.residual_mask, a, self._baseline(obs))

    # ---- Env API -------------------------------------------------------------------------
    def reset(self, key: jax.Array) -> EnvState:
        k_goal, k_params = jax.random.split(key)
        lo, hi = self.cfg.final_angle_range
        angle = jnp.deg2rad(jax.random.uniform(k_goal, (), jnp.float32, lo, hi))
        goal = jnp.concatenate([jnp.asarray(self.cfg.final_position, jnp.float32), jnp.reshape(angle, (1,))])
        params = self._sample_params(k_params)
        step = jnp.zeros((), jnp.int32)
        q_arm = self.home_pose(goal)
        qpos = self._data0.qpos.at[self._arm_q].set(q_arm).at[self._box_z].set(self._rest_z)
        # No mjx.forward: mjx.step recomputes every derived field from qpos / qvel, and the
        # observation reads qpos / qvel and the arm's bias forces, which vanish at rest.
        data = self._data0.replace(qpos=qpos)
        zero = jnp.zeros((), jnp.float32)
        obs = self._obs(data, goal, step, jnp.zeros(2, jnp.float32))
        info = {"goal": goal, "params": params, "step": step, "force_error_sum": zero}
        return EnvState(data=data, obs=obs, reward=zero, done=zero, truncated=zero,
                        metrics=self._metrics(obs, zero, zero), info=info)

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        if jnp.shape(action) != (self.action_size,):
            raise ValueError(f"action has shape {jnp.shape(action)}, expected ({self.action_size},)")
        a = self.applied_action(state.obs, action)
        info = state.info
        model = self.model_for(info["params"])

        def substep(_, carry):
            d, f = carry
            d = mjx.step(model, d)
            return d, f + self._tip_force(model, d)

        data, fsum = jax.lax.fori_loop(
            0, self.cfg.n_substeps, substep, (state.data.replace(ctrl=a), jnp.zeros(2, jnp.float32))
        )
        force = fsum / self.cfg.n_substeps
        force_error = jnp.linalg.norm(force - self.design(info["goal"], info["step"]).force)
        step = info["step"] + 1
        obs = self._obs(data, info["goal"], step, force)
        err_sum = info["force_error_sum"] + force_error
        if self.cfg.reward_type == "force":
            reward = -force_error
        else:
            reward = self.compute_reward(obs["achieved_goal"], obs["desired_goal"])
        zero = jnp.zeros((), jnp.float32)
        return state.replace(
            data=data, obs=obs, reward=reward.astype(jnp.float32), done=zero, truncated=zero,
            metrics=self._metrics(obs, force_error, err_sum / step),
            info=dict(info, step=step, force_error_sum=err_sum),
        )

    def compute_reward(self, achieved_goal: jax.Array, desired_goal: jax.Array) -> jax.Array:
        if self.cfg.reward_type == "force":
            raise ValueError("reward_type 'force' is not a function of the goals, so HER cannot relabel "
                             "it: use train.her.strategy=none, or reward_type 'sparse' / 'dense'")
        if self.cfg.reward_type == "sparse":
            return self.is_success(achieved_goal, desired_goal) - 1.0
        return -jnp.linalg.norm(achieved_goal - desired_goal, axis=-1).astype(jnp.float32)

    def is_success(self, achieved_goal: jax.Array, desired_goal: jax.Array) -> jax.Array:
        thr = self.cfg.success_threshold
        ok = (translation_error_pct(achieved_goal, desired_goal, self.start) < thr) & (
            rotation_error_pct(achieved_goal, desired_goal, self.start) < thr)
        return ok.astype(jnp.float32)

    def observation_spec(self) -> dict[str, tuple[int, ...]]:
        return {"observation": (spec.OBS_SIZE,), "achieved_goal": (3,), "desired_goal": (3,)}


class PusherPolicy1(PusherTask):
    """Box from (-0.1, 0.5) m to (-0.5, 0.35) m, turning to U(20, 30) deg."""

    DEFAULTS = POLICY1


class PusherPolicy2(PusherTask):
    """Box from (-0.1, 0.5) m to (-0.5, 0.7) m, turning to U(-40, -30) deg."""

    DEFAULTS = POLICY2
