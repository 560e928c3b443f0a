"""The Fetch tasks' shared env, :class:`FetchBase`, on a primitive Cartesian gripper, with its
rotation helpers; each task (``reach.py``, ``push.py``, ...) sets its scene and defaults."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from envs.mjx_quiet import mjx

from envs import mjcf
from envs.env import EnvState
from envs.fetch.options import DISPLACEMENT, FetchConfig

TABLE_Z = 0.4
FINGER_CTRL_MAX = 0.2  # the real finger actuators' ctrlrange is [0, 0.2]
# The grip height at which the real pads rest on the table (Slide's reset, pressed onto it): where
# the pads collide with the table (Push, Slide) the table stops the gripper; elsewhere the
# servo's range ends here.
GRIP_Z_MIN = 0.4127
# geom type -> index of its half-height in geom_size (the object's rest height per size).
_HALF_HEIGHT_INDEX = {int(mujoco.mjtGeom.mjGEOM_BOX): 2, int(mujoco.mjtGeom.mjGEOM_CYLINDER): 1}


def quat_to_mat(q: jax.Array) -> jax.Array:
    """MuJoCo quaternion (w, x, y, z) -> rotation matrix (body frame to world frame)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.stack([
        jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)]),
        jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)]),
        jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]),
    ])


def mat_to_euler(m: jax.Array) -> jax.Array:
    """Rotation matrix -> the Euler angles ``(a, b, c)`` of Fetch's observation (gymnasium-
    robotics' ``rotations.mat2euler``): ``m = Rx(a) Ry(b) Rz(c)``, ``b`` in [-pi/2, pi/2]. At
    ``|b| = pi/2`` (gimbal lock) ``a`` is 0 and ``c`` carries the whole remaining rotation."""
    cos_b = jnp.sqrt(m[2, 2] ** 2 + m[1, 2] ** 2)
    regular = cos_b > 1e-6
    a = jnp.where(regular, jnp.arctan2(-m[1, 2], m[2, 2]), 0.0)
    b = jnp.arctan2(m[0, 2], cos_b)
    c = jnp.where(regular, jnp.arctan2(-m[0, 1], m[0, 0]), jnp.arctan2(m[1, 0], m[1, 1]))
    return jnp.stack([a, b, c])


def goal_distance(a: jax.Array, b: jax.Array) -> jax.Array:
    return jnp.linalg.norm(a - b, axis=-1)


class FetchBase(mjcf.MjxTask):
    """Fetch-style task on a primitive Cartesian gripper; subclasses set ``ASSET`` and the hooks.

    The conventions of gymnasium-robotics Fetch are kept (docs/fetch_fidelity.md): 25 Hz
    control (20 substeps of 2 ms), 50-step episodes without early termination, action
    ``[dx, dy, dz, grip]`` in [-1, 1] with a 5 cm displacement scale, the 25-D observation order,
    goal sampling, sparse reward ``-(d > 0.05)`` (dense ``-d`` as an option).

    The 7-DoF arm and its meshes are replaced by a gravity-compensated gripper on three
    world-aligned slide joints driven by position servos: the servo target is the current grip
    position plus the commanded displacement, what Fetch does with its mocap weld, without the
    weld's constraint rows. The servo's stiffness and damping are fitted to the real gripper's
    measured lag (0.61 of the command realised in a first step from rest, 0.66 in later ones; the
    assets say how). Resets put the gripper where the real envs' resets do (``initial_gripper``,
    measured on the v4 envs). With ``block_gripper`` the fingers are fixed closed and read 0,
    as the real env pins them; otherwise the finger servo target is the current opening plus
    ``grip``, clamped to [0, 0.2] (Fetch's relative command: 0 holds, +-1 opens or closes fully).
    The table top is a plane while the object's centre is above the table's footprint, and the
    floor once it has left it, so an object pushed over an edge falls.

    Per-episode randomisation (driven by the reset key): table-object friction, object mass and
    object size, each uniform in its configured range, applied by replacing those fields of
    the MJX model inside ``step`` (the values live in ``EnvState.info["params"]``). The size is the
    object geom's first size entry (a box's half-size, a cylinder's radius); the geom, its
    bounding radius and its rest height above the table scale uniformly with it.
    """

    ASSET: str = ""
    HAS_OBJECT: bool = True
    # Added to the object's observed height (and the goals'): where the real object rests
    # deeper in the real table than ours, its observation reads as the real one's.
    OBJECT_OBS_DZ: float = 0.0
    action_size = 4
    goal_conditioned = True

    def __init__(self, cfg: FetchConfig):
        super().__init__(cfg, "envs.fetch", self.ASSET)
        # sparse: -1 or 0; dense: -d, never above 0.
        self.reward_bounds = (-1.0, 0.0) if cfg.reward_type == "sparse" else (-math.inf, 0.0)
        self._init_gripper(self.mj_model, cfg)
        if self.HAS_OBJECT:
            self._init_object(self.mj_model)
        self._data0 = mjx.make_data(self.mjx_model)

    def _init_gripper(self, m: mujoco.MjModel, cfg: FetchConfig) -> None:
        """The grip's and fingers' ids and addresses, its servo range, and its reset position."""
        self._grip_site = m.site("grip").id
        self._grip_home = jnp.asarray(m.body("gripper").pos, jnp.float32)
        self._grip_qadr = jnp.asarray([m.joint(n).qposadr[0] for n in ("grip_x", "grip_y", "grip_z")])
        self._grip_vadr = jnp.asarray([m.joint(n).dofadr[0] for n in ("grip_x", "grip_y", "grip_z")])
        # Blocked scenes have no finger joints: their fingers are fixed closed and read 0.
        self._has_fingers = not cfg.block_gripper
        joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) >= 0 for n in ("finger_l", "finger_r")]
        if self._has_fingers and not all(joints):
            raise ValueError(f"block_gripper=False needs finger joints, and {self.ASSET} has none "
                             f"(its fingers are fixed closed): keep block_gripper=True")
        if self._has_fingers:
            self._finger_qadr = jnp.asarray([m.joint(n).qposadr[0] for n in ("finger_l", "finger_r")])
            self._finger_vadr = jnp.asarray([m.joint(n).dofadr[0] for n in ("finger_l", "finger_r")])
        elif any(joints):
            raise ValueError(f"{self.ASSET}: block_gripper needs a scene without finger joints")
        lo = m.actuator_ctrlrange[:3, 0].copy()
        self._grip_ctrl_lo = jnp.asarray(lo, jnp.float32)
        self._grip_ctrl_hi = jnp.asarray(m.actuator_ctrlrange[:3, 1], jnp.float32)
        self.initial_gripper = jnp.asarray(cfg.initial_gripper, jnp.float32)
        lo_xyz = np.asarray(m.body("gripper").pos) + lo
        hi_xyz = np.asarray(m.body("gripper").pos) + m.actuator_ctrlrange[:3, 1]
        if not np.all((lo_xyz <= cfg.initial_gripper) & (np.asarray(cfg.initial_gripper) <= hi_xyz)):
            raise ValueError(f"initial_gripper {cfg.initial_gripper} is outside the gripper's reach "
                             f"{lo_xyz.round(4).tolist()} .. {hi_xyz.round(4).tolist()}")

    def _init_object(self, m: mujoco.MjModel) -> None:
        """The object's and table's ids and addresses, and the per-size factors of its randomisation."""
        self._obj_body = m.body("object").id
        self._obj_geom = m.geom("object").id
        self._obj_qadr = int(m.joint("object").qposadr[0])
        self._obj_vadr = int(m.joint("object").dofadr[0])
        self._table_pair = m.pair("object_table").id
        self._table_top = m.geom("table_top").id
        table = m.geom("table_vis")
        centre = np.asarray(m.body("table").pos)[:2] + np.asarray(table.pos)[:2]
        self._table_lo = jnp.asarray(centre - table.size[:2], jnp.float32)
        self._table_hi = jnp.asarray(centre + table.size[:2], jnp.float32)
        size0 = m.geom_size[self._obj_geom]
        # Per unit of size[0]: the geom's size vector, bounding radius and rest height.
        self._geom_size_per_size = jnp.asarray(size0 / size0[0], jnp.float32)
        self._rbound_per_size = float(m.geom_rbound[self._obj_geom] / size0[0])
        gtype = int(m.geom_type[self._obj_geom])
        if gtype not in _HALF_HEIGHT_INDEX:
            raise ValueError(f"{self.ASSET}: object geom must be a box or a cylinder, got type {gtype}")
        self._rest_per_size = float(size0[_HALF_HEIGHT_INDEX[gtype]] / size0[0])
        self._inertia_per_mass_size2 = jnp.asarray(
            m.body_inertia[self._obj_body] / (m.body_mass[self._obj_body] * size0[0] ** 2),
            jnp.float32,
        )
        # mj_setConst's inverse weights of the free object (MJX scales the contacts' softness
        # by them) are 1/mass for its translation and 1/(mass size[0]^2) for its rotation:
        # these are their factors, so a randomised box gets its own.
        mass0, v = m.body_mass[self._obj_body], self._obj_vadr
        self._body_invweight_per = m.body_invweight0[self._obj_body] * mass0 * np.array([1.0, size0[0] ** 2])
        self._dof_invweight_per = m.dof_invweight0[v:v + 6] * mass0 * np.repeat([1.0, size0[0] ** 2], 3)

    # ---- randomisation -------------------------------------------------------------------
    def _sample_params(self, key: jax.Array) -> dict:
        if not self.HAS_OBJECT:
            return {}
        kf, km, ks = jax.random.split(key, 3)
        u = lambda k, r: jax.random.uniform(k, (), jnp.float32, r[0], r[1])
        return {
            "friction": u(kf, self.cfg.friction_range),
            "mass": u(km, self.cfg.mass_range),
            "size": u(ks, self.cfg.size_range),
        }

    def model_for(self, params: dict) -> mjx.Model:
        """The MJX model with this episode's randomised fields."""
        m = self.mjx_model
        if not self.HAS_OBJECT:
            return m
        # A degenerate range is a constant: use the Python value, so under vmap the field
        # stays shared by all envs instead of becoming a per-env copy.
        c = self.cfg
        fric = c.friction_range[0] if c.friction_range[0] == c.friction_range[1] else params["friction"]
        mass = c.mass_range[0] if c.mass_range[0] == c.mass_range[1] else params["mass"]
        size = c.size_range[0] if c.size_range[0] == c.size_range[1] else params["size"]
        b, g, p, v = self._obj_body, self._obj_geom, self._table_pair, self._obj_vadr
        inv_t, inv_r = 1.0 / mass, 1.0 / (mass * size**2)
        # Constants in float64, as mj_setConst: the nominal box keeps the model's exact values.
        xp = np if isinstance(inv_t, float) and isinstance(inv_r, float) else jnp
        return m.replace(
            body_invweight0=m.body_invweight0.at[b].set(xp.stack([inv_t, inv_r]) * self._body_invweight_per),
            dof_invweight0=m.dof_invweight0.at[v:v + 6].set(xp.stack([inv_t] * 3 + [inv_r] * 3) * self._dof_invweight_per),
            pair_friction=m.pair_friction.at[p, 0].set(fric).at[p, 1].set(fric),
            geom_size=m.geom_size.at[g].set(self._geom_size_per_size * size),
            geom_rbound=m.geom_rbound.at[g].set(self._rbound_per_size * size),
            body_mass=m.body_mass.at[b].set(mass),
            body_inertia=m.body_inertia.at[b].set(self._inertia_per_mass_size2 * mass * size**2),
        )

    def _table_under(self, model: mjx.Model, data: mjx.Data) -> mjx.Model:
        """The model with the table top where the object meets it: the table's plane while the
        object's centre is above the table's footprint and the top, the floor's height once it
        has left (so it falls, and stays down)."""
        obj = data.qpos[self._obj_qadr:self._obj_qadr + 3]
        over = jnp.all((obj[:2] >= self._table_lo) & (obj[:2] <= self._table_hi)) & (obj[2] > TABLE_Z)
        return model.replace(geom_pos=model.geom_pos.at[self._table_top, 2].set(jnp.where(over, TABLE_Z, 0.0)))

    def object_rest_z(self, params: dict) -> jax.Array:
        """Height of the object's centre when it rests upright on the table (scalar)."""
        return TABLE_Z + self._rest_per_size * params["size"]

    # ---- Env API -------------------------------------------------------------------------
    def reset(self, key: jax.Array) -> EnvState:
        kp, ko, kg = jax.random.split(key, 3)
        params = self._sample_params(kp)
        model = self.model_for(params)
        grip = self.initial_gripper
        qpos = self._data0.qpos.at[self._grip_qadr].set(grip - self._grip_home)
        ctrl = self._data0.ctrl.at[:3].set(grip - self._grip_home)
        if self.HAS_OBJECT:
            obj_xy = self._sample_object_xy(ko, grip[:2])
            obj_pos = jnp.concatenate([obj_xy, jnp.reshape(self.object_rest_z(params), (1,))])
            qpos = qpos.at[self._obj_qadr:self._obj_qadr + 3].set(obj_pos)
            qpos = qpos.at[self._obj_qadr + 3:self._obj_qadr + 7].set(jnp.array([1.0, 0.0, 0.0, 0.0]))
        data = self._data0.replace(qpos=qpos, qvel=jnp.zeros_like(self._data0.qvel), ctrl=ctrl)
        # Kinematics only, not mjx.forward: the observation reads qpos, qvel and site_xpos, and
        # mjx.step recomputes every other derived field from the state (qacc_warmstart included,
        # which forward leaves alone), so the episode is the same. The reset also sits in every
        # step's auto-reset branch, where collision and the constraint solve cost compile time.
        data = mjx.kinematics(model, data)
        goal = self._sample_goal(kg, params)
        info = {"goal": goal, "params": params}
        obs = self._obs(data, goal)
        zero = jnp.zeros((), jnp.float32)
        metrics = {"is_success": zero, "distance": goal_distance(obs["achieved_goal"], goal)}
        return EnvState(data=data, obs=obs, reward=zero, done=zero, truncated=zero, metrics=metrics, info=info)

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        if jnp.shape(action) != (self.action_size,):
            raise ValueError(f"action has shape {jnp.shape(action)}, expected ({self.action_size},)")
        a = jnp.clip(action, -1.0, 1.0)
        data = state.data
        grip = data.site_xpos[self._grip_site]
        target = jnp.clip(grip + DISPLACEMENT * a[:3] - self._grip_home, self._grip_ctrl_lo, self._grip_ctrl_hi)
        ctrl = data.ctrl.at[:3].set(target)
        if self._has_fingers:
            ctrl = ctrl.at[3:5].set(jnp.clip(data.qpos[self._finger_qadr] + a[3], 0.0, FINGER_CTRL_MAX))
        model = self.model_for(state.info["params"])
        if self.HAS_OBJECT:
            model = self._table_under(model, data)
        data = data.replace(ctrl=ctrl)
        data = jax.lax.fori_loop(0, self.cfg.n_substeps, lambda _, d: mjx.step(model, d), data)
        goal = state.info["goal"]
        obs = self._obs(data, goal)
        reward = self.compute_reward(obs["achieved_goal"], goal)
        metrics = {
            "is_success": self.is_success(obs["achieved_goal"], goal),
            "distance": goal_distance(obs["achieved_goal"], goal),
        }
        zero = jnp.zeros((), jnp.float32)
        return state.replace(data=data, obs=obs, reward=reward, done=zero, truncated=zero, metrics=metrics)

    def compute_reward(self, achieved_goal: jax.Array, desired_goal: jax.Array) -> jax.Array:
        d = goal_distance(achieved_goal, desired_goal)
        if self.cfg.reward_type == "sparse":
            return -(d > self.cfg.distance_threshold).astype(jnp.float32)
        return -d.astype(jnp.float32)

    def is_success(self, achieved_goal: jax.Array, desired_goal: jax.Array) -> jax.Array:
        return (goal_distance(achieved_goal, desired_goal) < self.cfg.distance_threshold).astype(jnp.float32)

    # ---- task hooks ----------------------------------------------------------------------
    def _sample_object_xy(self, key: jax.Array, grip_xy: jax.Array) -> jax.Array:
        """Gripper xy + U(-obj_range, obj_range)^2, resampled until >= 0.1 m from the gripper."""
        r = self.cfg.obj_range

        def cond(c):
            return (jnp.linalg.norm(c[1]) < 0.1) & (c[2] < 64)

        def body(c):
            k, _, n = c
            k, sub = jax.random.split(k)
            return k, jax.random.uniform(sub, (2,), jnp.float32, -r, r), n + 1

        k, sub = jax.random.split(key)
        first = jax.random.uniform(sub, (2,), jnp.float32, -r, r)
        _, off, _ = jax.lax.while_loop(cond, body, (k, first, jnp.int32(0)))
        # Degenerate ranges (obj_range < 0.1) cannot satisfy the rule: push out to 0.1 m.
        norm = jnp.linalg.norm(off)
        off = jnp.where(norm < 0.1, off / jnp.maximum(norm, 1e-6) * 0.1, off)
        off = jnp.where(norm < 1e-6, jnp.array([0.1, 0.0]), off)
        return grip_xy + off

    def _sample_goal(self, key: jax.Array, params: dict) -> jax.Array:
        k1, k2, k3 = jax.random.split(key, 3)
        r = self.cfg.target_range
        goal = self.initial_gripper + jax.random.uniform(k1, (3,), jnp.float32, -r, r)
        goal = goal + jnp.asarray(self.cfg.target_offset, jnp.float32)
        if not self.HAS_OBJECT:
            return goal
        z = self.object_rest_z(params) + self.OBJECT_OBS_DZ
        if self.cfg.target_in_the_air:
            lift = jnp.where(jax.random.uniform(k2) < 0.5, jax.random.uniform(k3, (), jnp.float32, 0.0, 0.45), 0.0)
            z = z + lift
        return goal.at[2].set(z)

    def _gripper_terms(self, data: mjx.Data) -> tuple:
        grip_pos = data.site_xpos[self._grip_site]
        grip_velp = data.qvel[self._grip_vadr] * self.dt
        if self._has_fingers:
            fingers = data.qpos[self._finger_qadr]
            finger_vel = data.qvel[self._finger_vadr] * self.dt
        else:
            fingers = finger_vel = jnp.zeros((2,), jnp.float32)
        return grip_pos, grip_velp, fingers, finger_vel

    def _obs(self, data: mjx.Data, goal: jax.Array) -> dict:
        grip_pos, grip_velp, fingers, finger_vel = self._gripper_terms(data)
        if not self.HAS_OBJECT:
            observation = jnp.concatenate([grip_pos, fingers, grip_velp, finger_vel])
            achieved = grip_pos
        else:
            q, v = self._obj_qadr, self._obj_vadr
            obj_pos = data.qpos[q:q + 3] + jnp.array([0.0, 0.0, self.OBJECT_OBS_DZ], jnp.float32)
            # A free joint's angular velocity is in the body's frame; Fetch observes it in the
            # world's (the site's ``xvelr``), like the linear one.
            rot = quat_to_mat(data.qpos[q + 3:q + 7])
            obj_rot = mat_to_euler(rot)
            obj_velp = data.qvel[v:v + 3] * self.dt - grip_velp
            obj_velr = rot @ data.qvel[v + 3:v + 6] * self.dt
            observation = jnp.concatenate([
                grip_pos, obj_pos, obj_pos - grip_pos, fingers, obj_rot,
                obj_velp, obj_velr, grip_velp, finger_vel,
            ])
            achieved = obj_pos
        return {
            "observation": observation.astype(jnp.float32),
            "achieved_goal": achieved.astype(jnp.float32),
            "desired_goal": goal.astype(jnp.float32),
        }

    def observation_spec(self) -> dict[str, tuple[int, ...]]:
        return {"observation": (25 if self.HAS_OBJECT else 10,), "achieved_goal": (3,), "desired_goal": (3,)}
