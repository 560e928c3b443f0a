"""PegInHole's options, defaults, scene constants and the action's scales; no physics, so
``envs.check_options`` validates a config's ``env.overrides`` before MuJoCo or JAX is imported."""

from __future__ import annotations

import dataclasses
import math

from envs.options import TaskOptions, choice, nonnegative, positive, positive_int

DISPLACEMENT = 0.05  # m of hand motion per unit of a position action (robosuite's OSC_POSE output_max)
ROTATION = 0.5       # rad of hand rotation per unit of a rotation action (the same)
PEG_LENGTH = 0.26    # m, base to tip (robosuite's peg: half-length 0.13)
PEG_RADIUS = 0.015   # m (the low end of robosuite's peg radius range)
HOLE_HALF_WIDTH = 0.025  # m: the square opening's half side (1 cm of clearance around the peg)
PANEL_HALF_THICKNESS = 0.02  # m: a peg jammed on the panel's face has parallel 0.15 > 0.14, a failure
HOLE_OFFSET = 0.15   # m from the panel hand to the hole's centre, along the hand's x axis
# Nominal hand poses (position, (w, x, y, z) quaternion): the peg points along +x at the hole,
# the hole's normal (the panel hand's z) points along -x at the peg, the panel held by its lower edge.
PEG_HAND = ((-0.3, 0.0, 1.0), (math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0))
HOLE_HAND = ((0.25, 0.0, 1.0 - HOLE_OFFSET), (math.sqrt(0.5), 0.0, -math.sqrt(0.5), 0.0))
# Where a hand target may go (world box, m): keeps a wild policy's hands in the scene.
WORKSPACE = ((-0.8, -0.6, 0.4), (0.8, 0.6, 1.6))


@dataclasses.dataclass(frozen=True)
class PegConfig(TaskOptions):
    """Task settings; every field can be overridden through ``envs.make(name, **overrides)``.

    Attributes:
      reward_type: "dense" (robosuite's shaped reward: reaching, perpendicular and parallel
        distance, alignment, plus 1 at success; for SAC) or "sparse" (``is_success - 1``).
      reward_scale: the dense reward's sum is multiplied by ``reward_scale / 5`` (robosuite's).
      perpendicular_threshold: success needs the hole's centre within this of the peg's axis (m).
      parallel_low: ... the hole's centre at least this far along the peg's axis from the
        peg's centre (m, negative: behind it) ...
      parallel_high: ... and at most this far ...
      cos_threshold: ... and |cos| of the angle between the peg's axis and the hole's normal above this.
      episode_length: control steps per episode (truncation).
      n_substeps: physics steps per control step.
      timestep: physics step in seconds (control dt = n_substeps * timestep).
      solver_iterations: MJX Newton iterations (opt.iterations).
      ls_iterations: MJX line-search iterations (opt.ls_iterations).
      position_noise: each hand starts at its nominal position plus U(-this, this) per axis (m).
      rotation_noise: each hand starts at its nominal orientation turned by U(0, this) rad
        about a uniformly random axis.
      grasp_offset: the peg sits in its hand shifted by U(-this, this) m along each of the
        hand's x and y (across the peg), per episode and unobserved (0: the nominal grasp).
      grasp_tilt: ... and tilted by U(0, this) rad about a random axis across the peg.
    """

    reward_type: str = choice("dense", ("dense", "sparse"))
    reward_scale: float = positive(1.0)
    perpendicular_threshold: float = positive(0.06)
    parallel_low: float = -0.12
    parallel_high: float = 0.14
    cos_threshold: float = positive(0.95)
    episode_length: int = positive_int(500)
    n_substeps: int = positive_int(25)
    timestep: float = positive(0.002)
    solver_iterations: int = positive_int(4)
    ls_iterations: int = positive_int(8)
    position_noise: float = nonnegative(0.05)
    rotation_noise: float = nonnegative(0.3)
    grasp_offset: float = nonnegative(0.02)
    grasp_tilt: float = nonnegative(0.1)

    def own_errors(self, checked: dict) -> list[str]:
        errors = []
        lo, hi = self.parallel_low, self.parallel_high
        numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in (lo, hi))
        if not numbers or not lo < hi:
            errors.append(f"parallel_low and parallel_high must be finite numbers with low < high, got {lo!r} and {hi!r}")
        if "cos_threshold" in checked and checked["cos_threshold"] >= 1.0:
            errors.append(f"cos_threshold must be below 1, got {checked['cos_threshold']}")
        if "rotation_noise" in checked and checked["rotation_noise"] > math.pi:
            errors.append(f"rotation_noise must be at most pi rad, got {checked['rotation_noise']}")
        if "position_noise" in checked and checked["position_noise"] > 0.15:
            errors.append(f"position_noise must be at most 0.15 m (the hands would start in each other), "
                          f"got {checked['position_noise']}")
        if "grasp_offset" in checked and checked["grasp_offset"] > 0.05:
            errors.append(f"grasp_offset must be at most 0.05 m (the peg would leave the hand), got {checked['grasp_offset']}")
        if "grasp_tilt" in checked and checked["grasp_tilt"] > 0.5:
            errors.append(f"grasp_tilt must be at most 0.5 rad, got {checked['grasp_tilt']}")
        return errors


PEG_IN_HOLE: dict = {}

TASKS = {"PegInHole": (PegConfig, PEG_IN_HOLE)}
