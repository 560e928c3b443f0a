"""The Fetch tasks' options and defaults, and the action's displacement scale; no physics, so
``envs.check_options`` validates a config's ``env.overrides`` before MuJoCo or JAX is imported."""

from __future__ import annotations

import dataclasses

from envs.options import TaskOptions, choice, nonnegative, positive, positive_int, value_range, vector

DISPLACEMENT = 0.05  # m of grip motion per unit action (the env's step, the controllers' inverse)


@dataclasses.dataclass(frozen=True)
class FetchConfig(TaskOptions):
    """Task settings; every field can be overridden through ``envs.make(name, **overrides)``.

    Attributes:
      reward_type: "sparse" gives -(d > distance_threshold); "dense" gives -d.
      distance_threshold: success radius in metres.
      episode_length: steps per episode (truncation).
      n_substeps: physics steps per control step.
      timestep: physics step in seconds (control dt = n_substeps * timestep).
      solver_iterations: MJX Newton iterations (opt.iterations).
      ls_iterations: MJX line-search iterations (opt.ls_iterations). 4, not MuJoCo's usual 8:
        under ``vmap`` the line search runs all of them at every Newton iteration, and every
        Fetch controller keeps its success at 4 (docs/solver.md). FetchPush's
        4,096-env training epoch is ~15 % shorter on an H200 at 4 than at 8.
      block_gripper: keep the fingers closed and ignore the grip action.
      initial_gripper: the grip site's position after a reset (the real v4 env's, measured:
        it depends on the task, see docs/fetch_fidelity.md).
      obj_range: half-width of the object's initial xy box around the gripper.
      target_range: half-width of the goal box around the initial gripper position.
      target_offset: offset of the goal box centre.
      target_in_the_air: half the goals are lifted by U(0, 0.45) m.
      friction_range: table-object sliding friction, uniform per episode.
      mass_range: object mass in kg, uniform per episode.
      size_range: object size in m, uniform per episode: the object geom's ``size[0]`` (a
        cube's half-size, a cylinder's radius); the geom scales uniformly from its XML size.
    """

    reward_type: str = choice("sparse", ("sparse", "dense"))
    distance_threshold: float = positive(0.05)
    episode_length: int = positive_int(50)
    n_substeps: int = positive_int(20)
    timestep: float = positive(0.002)
    solver_iterations: int = positive_int(4)
    ls_iterations: int = positive_int(4)
    block_gripper: bool = True
    initial_gripper: tuple = vector((1.3418, 0.7491, 0.5347))
    obj_range: float = nonnegative(0.15)
    target_range: float = nonnegative(0.15)
    target_offset: tuple = vector((0.0, 0.0, 0.0))
    target_in_the_air: bool = False
    friction_range: tuple = value_range((1.0, 1.0), low=0.0)
    mass_range: tuple = value_range((2.0, 2.0), low=1e-6)
    size_range: tuple = value_range((0.025, 0.025), low=0.005)


# Each task's defaults over FetchConfig's; TASKS: task name -> (config class, defaults).
REACH = dict(block_gripper=True, initial_gripper=(1.3418, 0.7491, 0.5347), target_range=0.15)
PUSH = dict(block_gripper=True, initial_gripper=(1.3455, 0.7490, 0.4136), obj_range=0.15, target_range=0.15)
SLIDE = dict(
    block_gripper=True,
    initial_gripper=(0.9927, 0.7490, 0.4127),  # the real robot base is moved back for Slide
    obj_range=0.1,
    target_range=0.3,
    target_offset=(0.4, 0.0, 0.0),
    friction_range=(0.1, 0.1),
    # With 4 Newton iterations the strike's contact impulse is far from converged (in C MuJoCo
    # too): the puck leaves spinning at 20-100 rad/s, tips and jumps; 8 converge.
    solver_iterations=8,
)
PICK_AND_PLACE = dict(
    block_gripper=False,
    initial_gripper=(1.3418, 0.7491, 0.5347),
    obj_range=0.15,
    target_range=0.15,
    target_in_the_air=True,
)

TASKS = {"FetchReach": (FetchConfig, REACH), "FetchPush": (FetchConfig, PUSH), "FetchSlide": (FetchConfig, SLIDE),
         "FetchPickAndPlace": (FetchConfig, PICK_AND_PLACE)}
