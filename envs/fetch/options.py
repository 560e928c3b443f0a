"""The Fetch tasks' options (``envs.make(name, **overrides)``) and their defaults, in a module
that imports no physics: ``envs.check_options`` validates a config's ``env.overrides`` with them
before MuJoCo, MJX or JAX is imported (the tasks in ``envs/fetch/`` build on them)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from envs.validation import check_range, did_you_mean


@dataclasses.dataclass(frozen=True)
class FetchConfig:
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

    reward_type: str = "sparse"
    distance_threshold: float = 0.05
    episode_length: int = 50
    n_substeps: int = 20
    timestep: float = 0.002
    solver_iterations: int = 4
    ls_iterations: int = 4
    block_gripper: bool = True
    initial_gripper: tuple = (1.3418, 0.7491, 0.5347)
    obj_range: float = 0.15
    target_range: float = 0.15
    target_offset: tuple = (0.0, 0.0, 0.0)
    target_in_the_air: bool = False
    friction_range: tuple = (1.0, 1.0)
    mass_range: tuple = (2.0, 2.0)
    size_range: tuple = (0.025, 0.025)

    def validated(self) -> "FetchConfig":
        errors = []

        def check(cond, msg):
            if not cond:
                errors.append(msg)

        check(self.reward_type in ("sparse", "dense"),
              f"reward_type must be 'sparse' or 'dense', got {self.reward_type!r}")
        for name in ("episode_length", "n_substeps", "solver_iterations", "ls_iterations"):
            v = getattr(self, name)
            check(isinstance(v, int) and not isinstance(v, bool) and v > 0,
                  f"{name} must be a positive integer, got {v!r}")
        for name in ("distance_threshold", "timestep"):
            v = getattr(self, name)
            check(isinstance(v, (int, float)) and math.isfinite(v) and v > 0,
                  f"{name} must be a positive finite number, got {v!r}")
        for name in ("obj_range", "target_range"):
            v = getattr(self, name)
            check(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0,
                  f"{name} must be a finite number >= 0, got {v!r}")
        for name in ("target_offset", "initial_gripper"):
            v = getattr(self, name)
            check(isinstance(v, (tuple, list)) and len(v) == 3
                  and all(isinstance(x, (int, float)) and math.isfinite(x) for x in v),
                  f"{name} must be 3 finite numbers, got {v!r}")
        ranges = {}
        for name, low in (("friction_range", 0.0), ("mass_range", 1e-6), ("size_range", 0.005)):
            try:
                ranges[name] = check_range(name, getattr(self, name), low=low)
            except ValueError as e:
                errors.append(str(e))
        if errors:
            raise ValueError("invalid task config: " + "; ".join(errors))
        return dataclasses.replace(
            self, target_offset=tuple(float(x) for x in self.target_offset),
            initial_gripper=tuple(float(x) for x in self.initial_gripper), **ranges
        )


def build_config(cls: type, defaults: dict, overrides: dict) -> Any:
    """A validated config of ``cls`` from task defaults and user overrides."""
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = [k for k in overrides if k not in fields]
    if unknown:
        raise ValueError(
            "unknown task option(s): "
            + ", ".join(f"{k!r}{did_you_mean(k, fields)}" for k in unknown)
            + f"; valid: {', '.join(sorted(fields))}"
        )
    return cls(**{**defaults, **overrides}).validated()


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
