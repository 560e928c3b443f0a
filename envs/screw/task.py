"""ScrewCap / ScrewCapTighten: turn a grasped bottle cap on a helical joint (after the Twist-RL
report), on MJX; :class:`ScrewCap` documents the physics, the friction law and the MDP."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from envs.mjx_quiet import mjx

from envs import mjcf
from envs.env import EnvState
from envs.options import build_config
from envs.screw.options import TIGHTEN, UNSCREW, ScrewConfig

GAMMA = 0.99  # the Twist-RL report's section 4.2; the discount to use in this task's configs
OBS_SIZE = 8


def quat_mul(a: jax.Array, b: jax.Array) -> jax.Array:
    """Hamilton product of (w, x, y, z) quaternions, ``[4] x [4] -> [4]``."""
    aw, av, bw, bv = a[0], a[1:], b[0], b[1:]
    return jnp.concatenate([jnp.reshape(aw * bw - jnp.dot(av, bv), (1,)), aw * bv + bw * av + jnp.cross(av, bv)])


class ScrewCap(mjcf.MjxTask):
    """Unscrew the cap by ``turns`` turns (``direction`` +1; "the report": the Twist-RL report).

    Physics (``assets/cap.xml``). The cap body carries a hinge and a slide about the same axis,
    coupled by the joint equality ``q_slide = pitch * q_hinge`` (polycoef ``0 pitch 0 0 0``,
    ``solimp 0.9999 0.9999 0.001``); ``gravcomp`` cancels its weight (the report ignores mass). The
    action is the axial torque ``tau_z = tau_max * a``, ``a`` in [-1, 1], applied by a motor on
    the hinge. The cap's inertia is the effective inertia of the grasped cap and hand about the
    axis, and a viscous hinge damping (thread lubricant, wrist compliance) bounds its speed, so
    the motion is close to the report's quasi-static picture. Contacts are off.

    Friction (the report's section 4.1). The hinge ``frictionloss`` (a Coulomb friction constraint; MJX
    supports it, and ``solimpfriction 0.999`` keeps creep below 0.01 rad/s at 90% of the limit)
    is set by the task before every physics substep:

    - sealed (``broken == 0``): the breakaway torque;
    - broken free, ``|omega| < stick_velocity``: the static friction torque;
    - broken free and turning: the (lower) dynamic friction torque.

    The seal breaks, for good, at the first control step whose ``|tau_z|`` exceeds the breakaway
    torque (either sign); the flag lives in ``EnvState.info["broken"]``.

    Solver. The Newton solver runs ``solver_iterations`` 4 with ``ls_iterations`` 16. At 8
    line-search iterations (the Fetch tasks' setting) the thread held while the torque changed
    smoothly but broke whenever it dropped sharply: a cap turning at 7 rad/s, its torque cut to
    0, stopped within a few substeps while the line search failed near the stiff friction
    constraint's kink, and the slide chattered free of the hinge, |q_slide - pitch * q_hinge|
    up to several cm (the goal is ~4 mm). At 9 it still broke on 0.1 % of random bang-bang
    episodes; 10 held them all, and 16 leaves a margin. Under vmap MJX runs the full line
    search on every step, so the margin costs time (~27 % against 8, measured on a 2-core
    CPU; docs/solver.md). C MuJoCo's line search needs 50 on the same states:
    ``tests/test_screw.py`` compares MJX against C at 50.

    Axis. The ``bottle`` body's orientation (``body_quat``) sets the screw axis ``h``: the
    configured ``axis`` tilted by an angle drawn from ``axis_tilt_range`` about a uniformly random
    perpendicular direction. ``h`` is read back from the simulator (``xaxis`` of the hinge).

    MDP (the report's section 4.2). Observation, 8 floats:
    ``[h (3), p (3), omega (1), broken (1)]`` where ``p`` is the displacement of the contact
    point (a site on the cap's rim) from its initial position, in metres. ``[h, p]`` alone is not
    Markov: the cap has inertia (``omega``, rad/s, the hinge velocity) and the friction law has
    memory (``broken``). The per-episode physical parameters (pitch, frictions, inertia) are not
    observed: as usual under domain randomisation the task is partially observed in them, and
    Markov when their ranges are degenerate.
    Goal: ``achieved_goal = [direction * (p . h)]`` (progress along the turning direction, m),
    ``desired_goal = [turns * 2 pi * pitch]`` (the rise of ``turns`` turns). Success when the
    progress reaches the goal (overshoot counts: the cap has come off / is on).
    Reward, named terms logged in ``metrics``:

    - ``reward_success = success_bonus * is_success``;
    - ``reward_progress = progress_share * success_bonus * clip(progress / goal, 0, 1)``;
    - ``reward_torque = -torque_penalty * |a|``.

    With ``success_reward: once`` the two goal terms are paid as increments instead: the bonus at
    the first step the goal is reached (``info["reached"]`` latches it), the progress term as the
    rise of the best progress so far (``info["best_progress"]``). Their sums over an episode are
    ``success_bonus`` and ``progress_share * success_bonus * best progress``, so speed earns only
    through the discount and the return is highest for the least total torque that succeeds
    (the report: "find the smallest torque possible"). Paid every step (the default), the bonus
    rewards finishing sooner, and here that agrees with low torque: the viscous damping c makes a
    turn at torque T take D = 2 pi c / (T - f) against friction f, so its torque-time T D falls
    as T rises, and full torque up to the goal, then none, is both the fastest and the cheapest
    (0.691 N m mean against the PD law's 0.775 on the CPU, benchmarks/RESULTS.md,
    ScrewCap). Once-paid terms depend on the episode's history, so the task is not
    ``relabelable`` (HER off), nor is ``terminate_on_success`` (HER would keep the original
    goal's termination); the observation does not carry the latches (the progress
    ``p . h`` and the goal show them as long as the cap does not turn back), and nothing pays
    for staying at the goal: pair ``once`` with ``terminate_on_success``.

    ``compute_reward(achieved, desired)`` returns the goal terms only (``reward_type`` "shaped":
    success + progress; "sparse": ``-(progress < goal)``; "dense": ``-|goal - progress|``); the
    torque term is added in ``step``, so HER must relabel as ``r - c(ag', g) + c(ag', g_new)``.
    Episodes last 50 control steps of 0.04 s; no early termination unless
    ``terminate_on_success``. Recommended discount (the report's): ``GAMMA = 0.99``.

    Per-episode randomisation (reset key): pitch, breakaway torque, static and dynamic friction,
    inertia and axis tilt, uniform in their ranges, applied by replacing MJX model fields inside
    ``step`` (values in ``EnvState.info["params"]``).
    """

    action_size = 1
    goal_conditioned = True
    goal_free_reward = True  # the torque penalty (env contract)
    DEFAULTS: dict = UNSCREW

    def __init__(self, **overrides):
        cfg = build_config(ScrewConfig, self.DEFAULTS, overrides)
        super().__init__(cfg, "envs.screw", "cap.xml")
        # HER recomputes the reward, not the termination: ending at the original goal's success
        # would mark relabelled transitions terminal at a goal they never reached.
        self.relabelable = cfg.success_reward == "every_step" and not cfg.terminate_on_success
        m = self.mj_model
        self._bottle = m.body("bottle").id
        self._cap = m.body("cap").id
        self._hinge = m.joint("cap_hinge").id
        self._hinge_q = int(m.joint("cap_hinge").qposadr[0])
        self._slide_q = int(m.joint("cap_slide").qposadr[0])
        self._hinge_v = int(m.joint("cap_hinge").dofadr[0])
        self._thread = m.equality("thread").id
        self._site = m.site("contact").id
        self._inertia_shape = m.body_inertia[self._cap] / m.body_inertia[self._cap, 2]
        base = np.zeros(4)
        mujoco.mju_quatZ2Vec(base, np.asarray(cfg.axis, np.float64))
        self._base_quat = jnp.asarray(base, jnp.float32)
        self._data0 = mjx.make_data(self.mjx_model)

    def edit_model(self, model: mujoco.MjModel) -> None:
        model.dof_damping[model.joint("cap_hinge").dofadr[0]] = self.cfg.damping

    # ---- randomisation -------------------------------------------------------------------
    def _sample_params(self, key: jax.Array) -> dict:
        c = self.cfg
        kp, kb, ks, kd, ki, kt, ka = jax.random.split(key, 7)
        u = lambda k, r: jax.random.uniform(k, (), jnp.float32, r[0], r[1])
        tilt, azimuth = u(kt, c.axis_tilt_range), u(ka, (0.0, 2 * math.pi))
        s = jnp.sin(0.5 * tilt)
        tilt_quat = jnp.stack([jnp.cos(0.5 * tilt), s * jnp.cos(azimuth), s * jnp.sin(azimuth), 0.0 * s])
        return {
            "pitch": u(kp, c.pitch_range),
            "breakaway": u(kb, c.breakaway_torque_range),
            "static": u(ks, c.static_friction_range),
            "dynamic": u(kd, c.dynamic_friction_range),
            "inertia": u(ki, c.inertia_range),
            "quat": quat_mul(self._base_quat, tilt_quat),
        }

    def model_for(self, params: dict) -> mjx.Model:
        """The MJX model with this episode's pitch, inertia and axis (frictions: ``_friction``)."""
        m, c = self.mjx_model, self.cfg
        # Degenerate ranges stay Python constants, shared by all envs under vmap.
        const = lambda r, v: r[0] if r[0] == r[1] else v
        pitch = const(c.pitch_range, params["pitch"])
        inertia = const(c.inertia_range, params["inertia"])
        quat = self._base_quat if c.axis_tilt_range == (0.0, 0.0) else params["quat"]
        return m.replace(
            eq_data=m.eq_data.at[self._thread, 1].set(pitch),
            body_inertia=m.body_inertia.at[self._cap].set(jnp.asarray(self._inertia_shape, jnp.float32) * inertia),
            # What mj_setConst computes for this inertia: the constraint softness scales with it.
            dof_invweight0=m.dof_invweight0.at[self._hinge_v].set(1.0 / inertia),
            body_quat=m.body_quat.at[self._bottle].set(quat),
        )

    def _friction(self, params: dict, broken: jax.Array, omega: jax.Array) -> jax.Array:
        """Hinge friction torque (N m) for the breakaway state and angular velocity."""
        moving = jnp.where(jnp.abs(omega) < self.cfg.stick_velocity, params["static"], params["dynamic"])
        return jnp.where(broken > 0, moving, params["breakaway"])

    # ---- Env API -------------------------------------------------------------------------
    def reset(self, key: jax.Array) -> EnvState:
        params = self._sample_params(key)
        # Kinematics only (xaxis, site_xpos): mjx.step recomputes every other derived field.
        data = mjx.kinematics(self.model_for(params), self._data0)
        zero = jnp.zeros((), jnp.float32)
        goal = jnp.reshape(self.cfg.turns * 2 * math.pi * params["pitch"], (1,)).astype(jnp.float32)
        info = {
            "goal": goal,
            "params": params,
            "contact0": data.site_xpos[self._site],
            "broken": zero,
            "abs_torque_sum": zero,
            "steps": zero,
            "reached": zero,  # latches for success_reward "once"
            "best_progress": zero,
            "thread_error": zero,
        }
        obs = self._obs(data, info)
        metrics = self._metrics(obs, info, (zero, zero, zero), zero)
        return EnvState(data=data, obs=obs, reward=zero, done=zero, truncated=zero, metrics=metrics, info=info)

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        if jnp.shape(action) != (self.action_size,):
            raise ValueError(f"action has shape {jnp.shape(action)}, expected ({self.action_size},)")
        a = jnp.clip(action[0], -1.0, 1.0)
        tau = self.cfg.tau_max * a
        info, params = state.info, state.info["params"]
        broken = jnp.maximum(info["broken"], (jnp.abs(tau) > params["breakaway"]).astype(jnp.float32))
        model = self.model_for(params)
        fl = model.dof_frictionloss

        def substep(_, d):
            friction = self._friction(params, broken, d.qvel[self._hinge_v])
            return mjx.step(model.replace(dof_frictionloss=fl.at[self._hinge_v].set(friction)), d)

        data = state.data.replace(ctrl=jnp.reshape(tau, (1,)).astype(jnp.float32))
        data = jax.lax.fori_loop(0, self.cfg.n_substeps, substep, data)
        thread = jnp.abs(data.qpos[self._slide_q] - model.eq_data[self._thread, 1] * data.qpos[self._hinge_q])
        info = dict(info, broken=broken, abs_torque_sum=info["abs_torque_sum"] + jnp.abs(tau),
                    steps=info["steps"] + 1.0, thread_error=jnp.maximum(info["thread_error"], thread))
        obs = self._obs(data, info)
        reward_torque = -self.cfg.torque_penalty * jnp.abs(a)
        success, progress = self._goal_terms(obs["achieved_goal"], obs["desired_goal"])
        if self.cfg.success_reward == "once":
            reached, best = jnp.maximum(info["reached"], success), jnp.maximum(info["best_progress"], progress)
            terms = (self.cfg.success_bonus * (reached - info["reached"]),
                     self._progress_reward(best) - self._progress_reward(info["best_progress"]))
            info = dict(info, reached=reached, best_progress=best)
            goal_reward = terms[0] + terms[1]
        else:
            shaped = self.cfg.reward_type == "shaped"
            terms = ((self.cfg.success_bonus * success, self._progress_reward(progress)) if shaped
                     else (jnp.zeros_like(success), jnp.zeros_like(success)))
            goal_reward = self.compute_reward(obs["achieved_goal"], obs["desired_goal"])
        reward = goal_reward + reward_torque
        metrics = self._metrics(obs, info, (*terms, reward_torque), broken)
        zero = jnp.zeros((), jnp.float32)
        done = metrics["is_success"] if self.cfg.terminate_on_success else zero
        return state.replace(data=data, obs=obs, reward=reward, done=done, truncated=zero, metrics=metrics, info=info)

    def _obs(self, data: mjx.Data, info: dict) -> dict:
        h = data.xaxis[self._hinge]
        p = data.site_xpos[self._site] - info["contact0"]
        omega = data.qvel[self._hinge_v]
        observation = jnp.concatenate([h, p, jnp.stack([omega, info["broken"]])])
        achieved = self.cfg.direction * jnp.dot(p, h)
        return {
            "observation": observation.astype(jnp.float32),
            "achieved_goal": jnp.reshape(achieved, (1,)).astype(jnp.float32),
            "desired_goal": info["goal"],
        }

    def _metrics(self, obs: dict, info: dict, terms: tuple, broken: jax.Array) -> dict:
        """``terms``: the step's (success, progress, torque) reward terms."""
        ag, dg = obs["achieved_goal"], obs["desired_goal"]
        success, progress = self._goal_terms(ag, dg)
        reward_success, reward_progress, reward_torque = terms
        return {
            "is_success": success,
            "distance": jnp.abs(dg[0] - ag[0]),
            "progress": progress,
            "broken_free": broken,
            "reward_success": reward_success,
            "reward_progress": reward_progress,
            "reward_torque": reward_torque,
            "goal_free_reward": reward_torque,  # HER keeps it when relabelling (env contract)
            # Running mean over the episode so far, N m: at the last step, the episode's mean.
            "mean_abs_torque": info["abs_torque_sum"] / jnp.maximum(info["steps"], 1.0),
            # Running max of |q_slide - pitch * q_hinge| (m) at the control steps: the solver's
            # convergence (see "Solver"), read by benchmarks/solver_check.py.
            "thread_error": info["thread_error"],
        }

    # ---- goal-conditioned reward ---------------------------------------------------------
    def _goal_terms(self, achieved_goal: jax.Array, desired_goal: jax.Array) -> tuple:
        """``(is_success, progress fraction in [0, 1])``, ``[..., 1] -> [...]`` each."""
        ag, dg = achieved_goal[..., 0], desired_goal[..., 0]
        reached = ag >= dg
        frac = jnp.clip(ag / jnp.maximum(dg, 1e-9), 0.0, 1.0)
        return reached.astype(jnp.float32), jnp.where(reached, 1.0, frac).astype(jnp.float32)

    def _progress_reward(self, progress: jax.Array) -> jax.Array:
        return (self.cfg.progress_share * self.cfg.success_bonus * progress).astype(jnp.float32)

    def compute_reward(self, achieved_goal: jax.Array, desired_goal: jax.Array) -> jax.Array:
        success, progress = self._goal_terms(achieved_goal, desired_goal)
        if self.cfg.reward_type == "shaped":
            return (self.cfg.success_bonus * success + self._progress_reward(progress)).astype(jnp.float32)
        if self.cfg.reward_type == "sparse":
            return success - 1.0
        return -jnp.abs(desired_goal[..., 0] - achieved_goal[..., 0]).astype(jnp.float32)

    def is_success(self, achieved_goal: jax.Array, desired_goal: jax.Array) -> jax.Array:
        return self._goal_terms(achieved_goal, desired_goal)[0]

    def observation_spec(self) -> dict[str, tuple[int, ...]]:
        return {"observation": (OBS_SIZE,), "achieved_goal": (1,), "desired_goal": (1,)}


class ScrewCapTighten(ScrewCap):
    """Screw a loosely seated cap in by ``turns`` turns (``direction`` -1, a weak seal)."""

    DEFAULTS = TIGHTEN
