"""NutAssembly: pick an octagonal nut off the table and drop it over a peg (after robosuite's
NutAssembly, the Residual Policy Learning report's section 5.4 and appendix A.3), on MJX;
:class:`NutAssembly` documents the scene, the observation, the action and the rewards."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from envs.mjx_quiet import mjx

from envs import mjcf
from envs.env import EnvState
from envs.nut.options import DISPLACEMENT, NUT_ASSEMBLY, NUT_HALF_HEIGHT, ROTATION, TABLE_Z, NutConfig
from envs.options import build_config

OBS_SIZE = 16
FINGER_OPEN = 0.045  # m each finger slides out at grip -1 (its joint's range)
GRIP_Z_MIN = TABLE_Z + 0.012  # lowest grip-site target: the finger pads' bottoms just above the table
LIFT_Z = TABLE_Z + 0.2  # robosuite's lifting target for the staged reward
# Staged reward multipliers (robosuite's NutAssembly.staged_rewards).
REACH, GRASP, LIFT, HOVER = 0.1, 0.35, 0.5, 0.7
# A finger-nut contact closer than this (m) counts as touching, for the grasp.
TOUCH = 1e-3


def yaw_quat(yaw: jax.Array) -> jax.Array:
    """(w, x, y, z) quaternion of a rotation by ``yaw`` about world z."""
    return jnp.stack([jnp.cos(0.5 * yaw), 0.0 * yaw, 0.0 * yaw, jnp.sin(0.5 * yaw)])


class NutAssembly(mjcf.MjxTask):
    """Put the nut over the peg (``assets/nut.xml``; "the report": the Residual Policy Learning
    report, appendix A.3; robosuite's NutAssembly with its round nut where the report is silent).

    Scene. A gravity-compensated parallel gripper on three world-aligned slides and a yaw
    hinge, each driven by a position servo whose target is the current pose plus the action's
    change (what robosuite's OSC_POSE does with its delta commands); two fingers (capsule
    pads) on position servos. An octagonal nut of eight box walls around an octagonal hole
    (inner apothem 22 mm, outer 34 mm, 30 mm tall, 91 g) with a handle tab on one face, dropped
    flat at a random position and yaw; a capsule peg of radius 12 mm (10 mm of clearance in
    the hole), its top 66 mm above the table, at a random position within 5 cm of robosuite's
    in x and in y (``peg_x_range``, ``peg_y_range``: robosuite's peg is fixed, and so would the
    desired goal be).

    Action, 7 floats in [-1, 1] (the report's): ``[dx, dy, dz]`` times 0.05 m, an axis-angle
    rotation change times 0.5 rad (robosuite's OSC_POSE scales), and the grip: -1 open, +1
    closed, absolute (robosuite's convention: the finger servo target is
    ``0.045 m * (1 - grip) / 2``). The gripper turns about world z only: the rotation's z
    component is applied, its x and y components are ignored (no roll or pitch joints).

    Observation, 16 floats: gripper position (3), gripper quaternion (4, MuJoCo's w x y z; the
    gripper frame's z axis points up), nut position (3, its hole's centre), nut quaternion (4),
    finger joint positions (2, each finger's opening in m); ``achieved_goal`` = the nut
    position, ``desired_goal`` = the peg's axis at the height of a seated nut's centre. The
    report's 20 floats are the first 14 and the two goals; the finger openings are added so
    the state is Markov for a learner (robosuite observes the finger joints too).

    Success (robosuite's ``on_peg``): the nut's centre within ``distance_threshold`` of the
    goal in x and in y, and within ``height_threshold - 0.015`` of it in z (i.e. below
    ``height_threshold`` above the table: around the peg, not lodged on its top). Rewards:
    "sparse" ``is_success - 1``; "dense" ``-|achieved - desired|``; "staged" (for SAC, not
    relabelable) robosuite's: ``is_success + max(reach, grasp, lift, hover)`` with
    ``reach = 0.1 (1 - tanh(10 |nut - gripper|))``, ``grasp = 0.35`` while both fingers touch the
    nut, ``lift = 0.35 + 0.15 (1 - tanh(15 max(0.2 - h, 0)))`` while grasped (``h`` the nut's
    height above the table), ``hover = lift + 0.2 (1 - tanh(10 d_xy))`` while grasped (``d_xy``
    from the nut to the peg's axis; robosuite does not gate hovering on the grasp, the report
    does). Each term is logged in ``metrics``. Episodes last 500 control steps of 0.05 s
    (robosuite's 20 Hz) and do not terminate early.
    """

    action_size = 7
    goal_conditioned = True

    def __init__(self, **overrides):
        cfg = build_config(NutConfig, NUT_ASSEMBLY, overrides)
        super().__init__(cfg, "envs.nut", "nut.xml")
        self.relabelable = cfg.reward_type != "staged"
        # sparse: -1 or 0; dense: -d; staged: success plus the best stage, at most HOVER.
        self.reward_bounds = {"sparse": (-1.0, 0.0), "dense": (-math.inf, 0.0),
                              "staged": (0.0, 1.0 + HOVER)}[cfg.reward_type]
        m = self.mj_model
        joint = lambda n: (int(m.joint(n).qposadr[0]), int(m.joint(n).dofadr[0]))
        self._grip_q = jnp.asarray([joint(n)[0] for n in ("grip_x", "grip_y", "grip_z")])
        self._yaw_q = joint("grip_yaw")[0]
        self._finger_q = jnp.asarray([joint(n)[0] for n in ("finger_l", "finger_r")])
        self._nut_q = joint("nut")[0]
        self._grip_site = m.site("grip").id
        self._grip_home = jnp.asarray(m.body("gripper").pos, jnp.float32)
        self._ctrl_lo = jnp.asarray(m.actuator_ctrlrange[:4, 0], jnp.float32)
        self._ctrl_hi = jnp.asarray(m.actuator_ctrlrange[:4, 1], jnp.float32)
        self._fingers = jnp.asarray([m.geom("finger_l").id, m.geom("finger_r").id])
        self._nut_geoms = jnp.asarray([g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body("nut").id])
        self._peg = m.body("peg").id
        self.initial_gripper = jnp.asarray(cfg.initial_gripper, jnp.float32)
        self._data0 = mjx.make_data(self.mjx_model)

    def model_for(self, params: dict) -> mjx.Model:
        """The MJX model with this episode's peg position (``params["peg"]``, x-y)."""
        c, m = self.cfg, self.mjx_model
        if c.peg_x_range[0] == c.peg_x_range[1] and c.peg_y_range[0] == c.peg_y_range[1]:
            # A fixed peg stays a Python constant, shared by all envs under vmap.
            return m.replace(body_pos=m.body_pos.at[self._peg].set((c.peg_x_range[0], c.peg_y_range[0], TABLE_Z)))
        return m.replace(body_pos=m.body_pos.at[self._peg].set(jnp.concatenate([params["peg"], jnp.full((1,), TABLE_Z)])))

    # ---- Env API -------------------------------------------------------------------------
    def reset(self, key: jax.Array) -> EnvState:
        kx, ky, kr, kpx, kpy = jax.random.split(key, 5)
        c = self.cfg
        u = lambda k, r: jax.random.uniform(k, (), jnp.float32, r[0], r[1])
        params = {"peg": jnp.stack([u(kpx, c.peg_x_range), u(kpy, c.peg_y_range)])}
        goal = jnp.concatenate([params["peg"], jnp.full((1,), TABLE_Z + NUT_HALF_HEIGHT, jnp.float32)])
        nut_pos = jnp.stack([u(kx, c.nut_x_range), u(ky, c.nut_y_range), jnp.float32(TABLE_Z + NUT_HALF_HEIGHT)])
        nut_yaw = u(kr, c.nut_yaw_range)
        grip = self.initial_gripper - self._grip_home
        qpos = self._data0.qpos.at[self._grip_q].set(grip)
        qpos = qpos.at[self._finger_q].set(FINGER_OPEN)
        qpos = qpos.at[self._nut_q:self._nut_q + 3].set(nut_pos)
        qpos = qpos.at[self._nut_q + 3:self._nut_q + 7].set(yaw_quat(nut_yaw))
        ctrl = self._data0.ctrl.at[:3].set(grip).at[4:6].set(FINGER_OPEN)
        data = self._data0.replace(qpos=qpos, qvel=jnp.zeros_like(self._data0.qvel), ctrl=ctrl)
        # Kinematics only: the observation reads qpos and site_xpos, and mjx.step recomputes the
        # rest (the reset also sits in every step's auto-reset branch).
        data = mjx.kinematics(self.model_for(params), data)
        obs = self._obs(data, goal)
        zero = jnp.zeros((), jnp.float32)
        metrics = self._metrics(obs, data, grasped=zero)
        return EnvState(data=data, obs=obs, reward=zero, done=zero, truncated=zero, metrics=metrics,
                        info={"goal": goal, "params": params})

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        if jnp.shape(action) != (self.action_size,):
            raise ValueError(f"action has shape {jnp.shape(action)}, expected ({self.action_size},)")
        a = jnp.clip(action, -1.0, 1.0)
        data = state.data
        pose = jnp.concatenate([data.qpos[self._grip_q], data.qpos[self._yaw_q][None]])
        change = jnp.concatenate([DISPLACEMENT * a[:3], ROTATION * a[5:6]])
        target = jnp.clip(pose + change, self._ctrl_lo, self._ctrl_hi)
        target = target.at[2].set(jnp.maximum(target[2], GRIP_Z_MIN - self._grip_home[2]))
        finger = FINGER_OPEN * 0.5 * (1.0 - a[6])
        data = data.replace(ctrl=jnp.concatenate([target, jnp.stack([finger, finger])]))
        model = self.model_for(state.info["params"])
        data = jax.lax.fori_loop(0, self.cfg.n_substeps, lambda _, d: mjx.step(model, d), data)
        obs = self._obs(data, state.info["goal"])
        metrics = self._metrics(obs, data, grasped=self.grasped(data))
        reward = (metrics["reward_staged"] if self.cfg.reward_type == "staged"
                  else self.compute_reward(obs["achieved_goal"], obs["desired_goal"]))
        zero = jnp.zeros((), jnp.float32)
        return state.replace(data=data, obs=obs, reward=reward, done=zero, truncated=zero, metrics=metrics)

    # ---- observation, grasp and rewards --------------------------------------------------
    def _obs(self, data: mjx.Data, goal: jax.Array) -> dict:
        grip = data.site_xpos[self._grip_site]
        q = self._nut_q
        nut = data.qpos[q:q + 3]
        observation = jnp.concatenate([grip, yaw_quat(data.qpos[self._yaw_q]), nut, data.qpos[q + 3:q + 7],
                                       data.qpos[self._finger_q]])
        return {"observation": observation.astype(jnp.float32), "achieved_goal": nut.astype(jnp.float32),
                "desired_goal": goal}

    def grasped(self, data: mjx.Data) -> jax.Array:
        """1.0 while both fingers touch the nut (robosuite's ``_check_grasp``), from the contacts of
        the last physics substep."""
        contact = data._impl.contact
        g1, g2 = contact.geom[:, 0], contact.geom[:, 1]
        near = contact.dist < TOUCH
        on_nut = jnp.isin(g1, self._nut_geoms) | jnp.isin(g2, self._nut_geoms)
        touch = [jnp.any(near & on_nut & ((g1 == f) | (g2 == f))) for f in (self._fingers[0], self._fingers[1])]
        return (touch[0] & touch[1]).astype(jnp.float32)

    def _metrics(self, obs: dict, data: mjx.Data, grasped: jax.Array) -> dict:
        o, ag, dg = obs["observation"], obs["achieved_goal"], obs["desired_goal"]
        success = self.is_success(ag, dg)
        reach = REACH * (1.0 - jnp.tanh(10.0 * jnp.linalg.norm(ag - o[0:3])))
        lift = grasped * (GRASP + (LIFT - GRASP) * (1.0 - jnp.tanh(15.0 * jnp.maximum(LIFT_Z - ag[2], 0.0))))
        hover = grasped * (lift + (HOVER - LIFT) * (1.0 - jnp.tanh(10.0 * jnp.linalg.norm(ag[:2] - dg[:2]))))
        staged = success + jnp.maximum(jnp.maximum(reach, GRASP * grasped), jnp.maximum(lift, hover))
        f = lambda x: jnp.asarray(x, jnp.float32)
        return {"is_success": success, "distance": f(jnp.linalg.norm(ag - dg)), "grasped": f(grasped),
                "lift": f(ag[2] - (TABLE_Z + NUT_HALF_HEIGHT)), "reward_reach": f(reach),
                "reward_grasp": f(GRASP * grasped), "reward_lift": f(lift), "reward_hover": f(hover),
                "reward_staged": f(staged)}

    def compute_reward(self, achieved_goal: jax.Array, desired_goal: jax.Array) -> jax.Array:
        if self.cfg.reward_type == "dense":
            return -jnp.linalg.norm(achieved_goal - desired_goal, axis=-1).astype(jnp.float32)
        # "staged" has no goal-only form: this is its success part (HER is off for it).
        return self.is_success(achieved_goal, desired_goal) - 1.0

    def is_success(self, achieved_goal: jax.Array, desired_goal: jax.Array) -> jax.Array:
        d = jnp.abs(achieved_goal - desired_goal)
        c = self.cfg
        on = (d[..., 0] < c.distance_threshold) & (d[..., 1] < c.distance_threshold) \
            & (d[..., 2] < c.height_threshold - NUT_HALF_HEIGHT)
        return on.astype(jnp.float32)

    def observation_spec(self) -> dict[str, tuple[int, ...]]:
        return {"observation": (OBS_SIZE,), "achieved_goal": (3,), "desired_goal": (3,)}
