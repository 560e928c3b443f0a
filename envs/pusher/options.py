"""The pusher tasks' options (``envs.make(name, **overrides)``) and their defaults, in a module
that imports no physics: ``envs.check_options`` validates a config's ``env.overrides`` with them
before MuJoCo or MJX is imported (``envs/pusher/task.py`` builds on them; checking
``masked_controller`` imports the pusher's controllers, which need JAX)."""

from __future__ import annotations

import dataclasses
import math

from envs.pusher import spec
from envs.validation import check_range

# A masked joint gets one of the pusher's registered controllers (PusherConfig.masked_controller),
# looked up in the task registry (envs/__init__.py) rather than listed twice.
_REGISTRY_NAME = "PusherPolicy1"  # both pusher tasks register the same controllers


def _registry():
    import envs  # the registry imports this module lazily, so importing it here is not circular

    return envs


@dataclasses.dataclass(frozen=True)
class PusherConfig:
    """Task settings; every field can be overridden through ``envs.make(name, **overrides)``.

    Attributes:
      reward_type: "sparse" (-(not success)), "dense" (-|ag - dg|) or "force" (the paper's).
      success_threshold: success when both final errors are below this many percent.
      episode_length: control steps per episode (truncation).
      n_substeps: physics steps per control step.
      timestep: physics step in seconds.
      solver_iterations: MJX Newton iterations (opt.iterations).
      ls_iterations: MJX line-search iterations (opt.ls_iterations).
      push_duration: seconds the design takes from the start to the final pose.
      final_position: final box position (x, y) in metres.
      final_angle_range: final box angle in degrees, uniform per episode; must not contain 0.
      mass_range: box mass in kg, uniform per episode.
      friction_range: box-floor Coulomb coefficient, uniform per episode.
      residual_joints: joint indices (0, 1, 2) whose action the policy sets; the others get
        the action of the controller ``masked_controller`` names.
      masked_controller: "baseline" or "feedback", the controller whose action the joints
        outside ``residual_joints`` get (with its default parameters). The feedback controller
        sets it to "feedback" (its ``env_overrides``), so a residual over ``feedback`` gets
        ``feedback`` on the masked joints too.
    """

    reward_type: str = "sparse"
    success_threshold: float = 10.0
    episode_length: int = 500
    n_substeps: int = 5
    timestep: float = 0.002
    solver_iterations: int = 4
    ls_iterations: int = 8
    push_duration: float = spec.DURATION
    final_position: tuple = (-0.5, 0.35)
    final_angle_range: tuple = (20.0, 30.0)
    mass_range: tuple = (spec.MASS, spec.MASS)
    friction_range: tuple = (spec.FRICTION, spec.FRICTION)
    residual_joints: tuple = (0, 1, 2)
    masked_controller: str = "baseline"

    def validated(self) -> "PusherConfig":
        errors = []

        def check(cond, msg):
            if not cond:
                errors.append(msg)

        check(self.reward_type in ("sparse", "dense", "force"),
              f"reward_type must be 'sparse', 'dense' or 'force', got {self.reward_type!r}")
        for name in ("episode_length", "n_substeps", "solver_iterations", "ls_iterations"):
            v = getattr(self, name)
            check(isinstance(v, int) and not isinstance(v, bool) and v > 0,
                  f"{name} must be a positive integer, got {v!r}")
        for name in ("success_threshold", "timestep", "push_duration"):
            v = getattr(self, name)
            check(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0,
                  f"{name} must be a positive finite number, got {v!r}")
        pos = self.final_position
        check(isinstance(pos, (tuple, list)) and len(pos) == 2
              and all(isinstance(x, (int, float)) and math.isfinite(x) for x in pos),
              f"final_position must be (x, y) in metres, got {pos!r}")
        ranges = {}
        for name, low in (("final_angle_range", -90.0), ("mass_range", 1e-3), ("friction_range", 0.0)):
            try:
                ranges[name] = check_range(name, getattr(self, name), low=low)
            except ValueError as e:
                errors.append(str(e))
        angles = ranges.get("final_angle_range")
        if angles is not None:
            check(angles[0] * angles[1] > 0 and angles[1] <= 90.0,
                  f"final_angle_range must lie in (0, 90] or [-90, 0) degrees (a rotation about a pole "
                  f"needs a non-zero angle), got {self.final_angle_range!r}")
        joints = self.residual_joints
        ok = (isinstance(joints, (tuple, list)) and len(joints) > 0 and len(set(joints)) == len(joints)
              and all(isinstance(j, int) and not isinstance(j, bool) and 0 <= j < 3 for j in joints))
        check(ok, f"residual_joints must be distinct joint indices from (0, 1, 2), got {joints!r}")
        # The masked joints' law is called without controller state: stateless controllers only.
        reg = _registry()
        allowed = [n for n in reg.controller_names(_REGISTRY_NAME)
                   if not reg.make_controller(_REGISTRY_NAME, n).stateful]
        check(self.masked_controller in allowed,
              f"masked_controller must be one of the pusher's stateless controllers {allowed}, "
              f"got {self.masked_controller!r}")
        if errors:
            raise ValueError("invalid task config: " + "; ".join(errors))
        return dataclasses.replace(
            self, final_position=tuple(float(x) for x in pos), residual_joints=tuple(sorted(joints)), **ranges
        )


# Each task's defaults over PusherConfig's; TASKS: task name -> (config class, defaults).
POLICY1 = dict(final_position=(-0.5, 0.35), final_angle_range=(20.0, 30.0))
POLICY2 = dict(final_position=(-0.5, 0.7), final_angle_range=(-40.0, -30.0))

TASKS = {"PusherPolicy1": (PusherConfig, POLICY1), "PusherPolicy2": (PusherConfig, POLICY2)}
