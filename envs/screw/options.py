"""The screw-cap tasks' options (``envs.make(name, **overrides)``) and their defaults, in a
module that imports no physics: ``envs.check_options`` validates a config's ``env.overrides``
with them before MuJoCo, MJX or JAX is imported (``envs/screw/task.py`` builds on them)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from envs.validation import check_range


@dataclasses.dataclass(frozen=True)
class ScrewConfig:
    """Task settings; every field can be overridden through ``envs.make(name, **overrides)``.

    Attributes:
      direction: +1 unscrews (the cap rises along h under positive torque), -1 screws it in.
      turns: success after this many turns in ``direction``.
      reward_type: "shaped" (the report's 4.2), "sparse" (-(not reached)) or "dense" (-distance).
      success_bonus: reward per step while successful ("shaped"), or once (``success_reward``).
      success_reward: "every_step" (one reading of the report's 4.2) or "once" (the bonus at
        the first success, progress as increments of the best progress; "shaped" only).
      progress_share: progress reward at full progress, as a share of the success bonus.
      torque_penalty: penalty per unit |a| (a = tau_z / tau_max), every reward type.
      terminate_on_success: end the episode (done = 1) at success.
      tau_max: torque at |a| = 1, N m.
      episode_length: control steps per episode (truncation).
      n_substeps: physics steps per control step.
      timestep: physics step, s.
      solver_iterations: MJX Newton iterations.
      ls_iterations: MJX line-search iterations (16, not 8: see "Solver" in the module docstring).
      damping: viscous hinge damping, N m s / rad.
      stick_velocity: below this |omega| (rad/s) a broken-free cap has static friction.
      axis: nominal screw axis (normalised here).
      axis_tilt_range: tilt of h from ``axis`` in rad, uniform per episode.
      pitch_range: thread pitch in m / rad (lead per turn = 2 pi pitch), uniform per episode.
      breakaway_torque_range: friction torque of the sealed cap, N m.
      static_friction_range: friction torque of a broken-free cap at rest, N m.
      dynamic_friction_range: friction torque of a turning cap, N m.
      inertia_range: effective inertia about the axis, kg m^2.
    """

    direction: int = 1
    turns: float = 1.0
    reward_type: str = "shaped"
    success_bonus: float = 1.0
    success_reward: str = "every_step"
    progress_share: float = 0.2
    torque_penalty: float = 0.05
    terminate_on_success: bool = False
    tau_max: float = 1.5
    episode_length: int = 50
    n_substeps: int = 20
    timestep: float = 0.002
    solver_iterations: int = 4
    ls_iterations: int = 16
    damping: float = 0.2
    stick_velocity: float = 0.05
    axis: tuple = (0.0, 0.0, 1.0)
    axis_tilt_range: tuple = (0.0, 0.0)
    pitch_range: tuple = (0.0005, 0.0008)
    breakaway_torque_range: tuple = (0.6, 1.0)
    static_friction_range: tuple = (0.15, 0.25)
    dynamic_friction_range: tuple = (0.08, 0.12)
    inertia_range: tuple = (0.0005, 0.002)

    def validated(self) -> "ScrewConfig":
        errors = []

        def check(cond, msg):
            if not cond:
                errors.append(msg)

        def number(v):
            return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

        check(self.direction in (1, -1) and not isinstance(self.direction, bool),
              f"direction must be 1 (unscrew) or -1 (screw in), got {self.direction!r}")
        check(self.reward_type in ("shaped", "sparse", "dense"),
              f"reward_type must be 'shaped', 'sparse' or 'dense', got {self.reward_type!r}")
        check(self.success_reward in ("every_step", "once"),
              f"success_reward must be 'every_step' or 'once', got {self.success_reward!r}")
        check(self.success_reward != "once" or self.reward_type == "shaped",
              f"success_reward 'once' pays the shaped reward's terms; reward_type is {self.reward_type!r}")
        check(isinstance(self.terminate_on_success, bool),
              f"terminate_on_success must be true or false, got {self.terminate_on_success!r}")
        for name in ("episode_length", "n_substeps", "solver_iterations", "ls_iterations"):
            v = getattr(self, name)
            check(isinstance(v, int) and not isinstance(v, bool) and v > 0,
                  f"{name} must be a positive integer, got {v!r}")
        for name in ("turns", "tau_max", "timestep", "stick_velocity"):
            v = getattr(self, name)
            check(number(v) and v > 0, f"{name} must be a positive finite number, got {v!r}")
        for name in ("success_bonus", "progress_share", "torque_penalty", "damping"):
            v = getattr(self, name)
            check(number(v) and v >= 0, f"{name} must be a finite number >= 0, got {v!r}")
        axis = tuple(self.axis) if isinstance(self.axis, (list, tuple)) else ()
        check(len(axis) == 3 and all(number(x) for x in axis) and np.linalg.norm(axis) > 1e-6,
              f"axis must be 3 finite numbers, not all zero, got {self.axis!r}")
        ranges = {}
        for name, low in (("axis_tilt_range", 0.0), ("pitch_range", 1e-6),
                          ("breakaway_torque_range", 0.0), ("static_friction_range", 0.0),
                          ("dynamic_friction_range", 0.0), ("inertia_range", 1e-6)):
            try:
                ranges[name] = check_range(name, getattr(self, name), low=low)
            except ValueError as e:
                errors.append(str(e))
        if len(ranges) == 6:
            tilt, brk = ranges["axis_tilt_range"], ranges["breakaway_torque_range"]
            sta, dyn = ranges["static_friction_range"], ranges["dynamic_friction_range"]
            check(tilt[1] <= math.pi / 2, f"axis_tilt_range must stay within [0, pi/2], got {tilt}")
            check(dyn[1] <= sta[0], "dynamic_friction_range high must be <= static_friction_range low "
                  f"(kinetic friction never exceeds static), got {dyn} and {sta}")
            check(sta[1] <= brk[0], "static_friction_range high must be <= breakaway_torque_range low, "
                  f"got {sta} and {brk}")
            check(number(self.tau_max) and brk[1] < self.tau_max,
                  f"tau_max must exceed breakaway_torque_range high {brk[1]}, got {self.tau_max!r}")
        if errors:
            raise ValueError("invalid task config: " + "; ".join(errors))
        unit = np.asarray(axis, np.float64) / np.linalg.norm(axis)
        return dataclasses.replace(self, axis=tuple(float(x) for x in unit), **ranges)


# Each task's defaults over ScrewConfig's; TASKS: task name -> (config class, defaults).
UNSCREW: dict = {}
TIGHTEN = {"direction": -1, "breakaway_torque_range": (0.25, 0.35)}

TASKS = {"ScrewCap": (ScrewConfig, UNSCREW), "ScrewCapTighten": (ScrewConfig, TIGHTEN)}
