"""The screw-cap tasks' options and defaults; no physics, so ``envs.check_options`` validates a
config's ``env.overrides`` before MuJoCo or JAX is imported."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from envs.options import (TaskOptions, choice, flag, is_number, nonnegative, positive, positive_int, value_range,
                          vector)


@dataclasses.dataclass(frozen=True)
class ScrewConfig(TaskOptions):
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
      ls_iterations: MJX line-search iterations (16, not 8: see "Solver" in ``envs.screw.task.ScrewCap``).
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

    direction: int = choice(1, {1: "unscrew", -1: "screw in"})
    turns: float = positive(1.0)
    reward_type: str = choice("shaped", ("shaped", "sparse", "dense"))
    success_bonus: float = nonnegative(1.0)
    success_reward: str = choice("every_step", ("every_step", "once"))
    progress_share: float = nonnegative(0.2)
    torque_penalty: float = nonnegative(0.05)
    terminate_on_success: bool = flag(False)
    tau_max: float = positive(1.5)
    episode_length: int = positive_int(50)
    n_substeps: int = positive_int(20)
    timestep: float = positive(0.002)
    solver_iterations: int = positive_int(4)
    ls_iterations: int = positive_int(16)
    damping: float = nonnegative(0.2)
    stick_velocity: float = positive(0.05)
    axis: tuple = vector((0.0, 0.0, 1.0), what="3 finite numbers, not all zero", nonzero=True)
    axis_tilt_range: tuple = value_range((0.0, 0.0), low=0.0)
    pitch_range: tuple = value_range((0.0005, 0.0008), low=1e-6)
    breakaway_torque_range: tuple = value_range((0.6, 1.0), low=0.0)
    static_friction_range: tuple = value_range((0.15, 0.25), low=0.0)
    dynamic_friction_range: tuple = value_range((0.08, 0.12), low=0.0)
    inertia_range: tuple = value_range((0.0005, 0.002), low=1e-6)

    def own_errors(self, checked: dict) -> list[str]:
        errors = []
        if self.success_reward == "once" and self.reward_type != "shaped":
            errors.append("success_reward 'once' pays the shaped reward's terms; "
                          f"reward_type is {self.reward_type!r}")
        if all(name in checked for name in _RANGES):  # compared only once each is a valid range
            errors += self._friction_errors(checked)
        return errors

    def _friction_errors(self, checked: dict) -> list[str]:
        """The ranges against each other: tilt, dynamic <= static <= breakaway < tau_max."""
        tilt, brk = checked["axis_tilt_range"], checked["breakaway_torque_range"]
        sta, dyn = checked["static_friction_range"], checked["dynamic_friction_range"]
        rules = [
            (tilt[1] <= math.pi / 2, f"axis_tilt_range must stay within [0, pi/2], got {tilt}"),
            (dyn[1] <= sta[0], "dynamic_friction_range high must be <= static_friction_range low "
             f"(kinetic friction never exceeds static), got {dyn} and {sta}"),
            (sta[1] <= brk[0], "static_friction_range high must be <= breakaway_torque_range low, "
             f"got {sta} and {brk}"),
            (is_number(self.tau_max) and brk[1] < self.tau_max,
             f"tau_max must exceed breakaway_torque_range high {brk[1]}, got {self.tau_max!r}"),
        ]
        return [message for ok, message in rules if not ok]

    def kept(self, checked: dict) -> dict:
        axis = np.asarray(checked["axis"], np.float64)
        return dict(checked, axis=tuple(float(x) for x in axis / np.linalg.norm(axis)))


_RANGES = tuple(f.name for f in dataclasses.fields(ScrewConfig) if f.name.endswith("_range"))

# Each task's defaults over ScrewConfig's; TASKS: task name -> (config class, defaults).
UNSCREW: dict = {}
TIGHTEN = {"direction": -1, "breakaway_torque_range": (0.25, 0.35)}

TASKS = {"ScrewCap": (ScrewConfig, UNSCREW), "ScrewCapTighten": (ScrewConfig, TIGHTEN)}
