"""The pusher tasks' options and defaults; no physics, so ``envs.check_options`` validates a
config's ``env.overrides`` before MuJoCo is imported (checking ``masked_controller`` imports the
pusher's controllers, which need JAX)."""

from __future__ import annotations

import dataclasses

from envs.options import TaskOptions, choice, positive, positive_int, value_range, vector
from envs.pusher import spec

# A masked joint gets one of the pusher's registered controllers (PusherConfig.masked_controller),
# looked up in the task registry (envs/__init__.py) rather than listed twice.
_REGISTRY_NAME = "PusherPolicy1"  # both pusher tasks register the same controllers


def _registry():
    import envs  # the registry imports this module lazily, so importing it here is not circular

    return envs


@dataclasses.dataclass(frozen=True)
class PusherConfig(TaskOptions):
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

    reward_type: str = choice("sparse", ("sparse", "dense", "force"))
    success_threshold: float = positive(10.0)
    episode_length: int = positive_int(500)
    n_substeps: int = positive_int(5)
    timestep: float = positive(0.002)
    solver_iterations: int = positive_int(4)
    ls_iterations: int = positive_int(8)
    push_duration: float = positive(spec.DURATION)
    final_position: tuple = vector((-0.5, 0.35), what="(x, y) in metres")
    final_angle_range: tuple = value_range((20.0, 30.0), low=-90.0)
    mass_range: tuple = value_range((spec.MASS, spec.MASS), low=1e-3)
    friction_range: tuple = value_range((spec.FRICTION, spec.FRICTION), low=0.0)
    residual_joints: tuple = (0, 1, 2)
    masked_controller: str = "baseline"

    def own_errors(self, checked: dict) -> list[str]:
        errors = []
        angles = checked.get("final_angle_range")
        if angles is not None and not (angles[0] * angles[1] > 0 and angles[1] <= 90.0):
            errors.append(f"final_angle_range must lie in (0, 90] or [-90, 0) degrees (a rotation about a pole "
                          f"needs a non-zero angle), got {self.final_angle_range!r}")
        joints = self.residual_joints
        if not (isinstance(joints, (tuple, list)) and len(joints) > 0 and len(set(joints)) == len(joints)
                and all(isinstance(j, int) and not isinstance(j, bool) and 0 <= j < 3 for j in joints)):
            errors.append(f"residual_joints must be distinct joint indices from (0, 1, 2), got {joints!r}")
        # The masked joints' law is called without controller state: stateless controllers only.
        reg = _registry()
        allowed = [n for n in reg.controller_names(_REGISTRY_NAME)
                   if not reg.make_controller(_REGISTRY_NAME, n).stateful]
        if self.masked_controller not in allowed:
            errors.append(f"masked_controller must be one of the pusher's stateless controllers {allowed}, "
                          f"got {self.masked_controller!r}")
        return errors

    def kept(self, checked: dict) -> dict:
        return dict(checked, residual_joints=tuple(sorted(self.residual_joints)))


# Each task's defaults over PusherConfig's; TASKS: task name -> (config class, defaults).
POLICY1 = dict(final_position=(-0.5, 0.35), final_angle_range=(20.0, 30.0))
POLICY2 = dict(final_position=(-0.5, 0.7), final_angle_range=(-40.0, -30.0))

TASKS = {"PusherPolicy1": (PusherConfig, POLICY1), "PusherPolicy2": (PusherConfig, POLICY2)}
