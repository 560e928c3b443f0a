"""NutAssembly's options and defaults, and the action's scales; no physics, so
``envs.check_options`` validates a config's ``env.overrides`` before MuJoCo or JAX is imported."""

from __future__ import annotations

import dataclasses

from envs.options import TaskOptions, choice, positive, positive_int, value_range, vector

DISPLACEMENT = 0.05  # m of gripper motion per unit of action[0:3] (robosuite's OSC_POSE output_max)
ROTATION = 0.5       # rad of gripper rotation per unit of action[3:6] (the same)
TABLE_Z = 0.8        # height of the table top, m (robosuite's table offset)
NUT_HALF_HEIGHT = 0.015  # m: the nut's centre rests this far above the table
PEG_XY = (0.23, -0.1)  # the peg's axis on the table in the scene file, m (robosuite's round peg)


@dataclasses.dataclass(frozen=True)
class NutConfig(TaskOptions):
    """Task settings; every field can be overridden through ``envs.make(name, **overrides)``.

    Attributes:
      reward_type: "sparse" gives -(not on the peg) (DDPG + HER); "dense" gives -|nut - goal|;
        "staged" gives robosuite's staged reward (reaching, grasping, lifting, hovering; 1 on
        the peg), which reads the gripper and the grasp, so HER cannot relabel it.
      distance_threshold: on the peg when the nut's centre is within this in x and in y of the
        peg's axis (robosuite's 0.03 m) ...
      height_threshold: ... and lower than this above the table (robosuite's 0.05 m).
      episode_length: control steps per episode (truncation).
      n_substeps: physics steps per control step.
      timestep: physics step in seconds (control dt = n_substeps * timestep).
      solver_iterations: MJX Newton iterations (opt.iterations).
      ls_iterations: MJX line-search iterations (opt.ls_iterations).
      initial_gripper: the grip site's position after a reset, m.
      nut_x_range: the nut's initial x, uniform per episode (robosuite's round nut, m).
      nut_y_range: the nut's initial y, uniform per episode.
      nut_yaw_range: the nut's initial rotation about world z in rad, uniform per episode.
      peg_x_range: the peg's x, uniform per episode (robosuite's peg is fixed at 0.23 m: a
        range of one point fixes it here too, and leaves the desired goal constant).
      peg_y_range: the peg's y, uniform per episode (robosuite's: -0.1 m).
    """

    reward_type: str = choice("sparse", ("sparse", "dense", "staged"))
    distance_threshold: float = positive(0.03)
    height_threshold: float = positive(0.05)
    episode_length: int = positive_int(500)
    n_substeps: int = positive_int(25)
    timestep: float = positive(0.002)
    solver_iterations: int = positive_int(4)
    ls_iterations: int = positive_int(8)
    initial_gripper: tuple = vector((-0.1, 0.0, 1.0))
    nut_x_range: tuple = value_range((-0.115, -0.11), low=-0.4)
    nut_y_range: tuple = value_range((-0.225, -0.11), low=-0.4)
    nut_yaw_range: tuple = value_range((0.0, 6.283185307179586), low=-6.283185307179586)
    peg_x_range: tuple = value_range((0.18, 0.28), low=-0.4)
    peg_y_range: tuple = value_range((-0.15, -0.05), low=-0.4)

    def own_errors(self, checked: dict) -> list[str]:
        errors = []
        for name in ("nut_x_range", "nut_y_range", "peg_x_range", "peg_y_range"):
            if name in checked and checked[name][1] > 0.4:
                errors.append(f"{name} must stay on the table, within [-0.4, 0.4] m, got {checked[name]}")
        if "height_threshold" in checked and checked["height_threshold"] <= NUT_HALF_HEIGHT:
            errors.append(f"height_threshold must exceed the resting nut's centre height {NUT_HALF_HEIGHT} m, "
                          f"got {checked['height_threshold']}")
        return errors


NUT_ASSEMBLY: dict = {}

TASKS = {"NutAssembly": (NutConfig, NUT_ASSEMBLY)}
