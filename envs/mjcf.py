"""A task simulated in MJX from one packaged MJCF asset: :func:`load_model` reads the asset
with the solver settings of the task's options, :class:`MjxTask` is the base that loads it,
puts it in MJX and names where an episode's drawn model fields live."""

from __future__ import annotations

import importlib.resources
from typing import Any

import mujoco

from envs.env import Env
from envs.mjx_quiet import mjx


def load_model(package: str, asset: str, *, timestep: float, solver_iterations: int, ls_iterations: int) -> mujoco.MjModel:
    """``package/assets/asset`` (an installed package resource) with ``opt`` set from the task."""
    xml = importlib.resources.files(package).joinpath("assets", asset).read_text()
    model = mujoco.MjModel.from_xml_string(xml)
    model.opt.timestep = timestep
    model.opt.iterations = solver_iterations
    model.opt.ls_iterations = ls_iterations
    return model


class MjxTask(Env):
    """An :class:`~envs.env.Env` stepped in MJX on the model of ``package/assets/asset``.

    The constructor sets the contract's ``cfg``, ``episode_length`` and ``dt`` (``n_substeps``
    physics steps of ``timestep`` per control step) from the task's options, and ``mj_model``
    (C MuJoCo, after :meth:`edit_model`) and ``mjx_model``. Whatever a task draws per episode
    in its model (a mass, a friction, a grasp offset) lives in ``EnvState.info["params"]``, and
    ``model_for(info["params"])`` is the MJX model that episode steps.
    """

    def __init__(self, cfg: Any, package: str, asset: str):
        self.cfg = cfg
        self.episode_length = cfg.episode_length
        self.dt = cfg.n_substeps * cfg.timestep
        self.mj_model = load_model(package, asset, timestep=cfg.timestep, solver_iterations=cfg.solver_iterations,
                                   ls_iterations=cfg.ls_iterations)
        self.edit_model(self.mj_model)
        self.mjx_model = mjx.put_model(self.mj_model)

    def edit_model(self, model: mujoco.MjModel) -> None:
        """Sets the loaded model's fields that the task's options decide (none by default)."""

    def model_for(self, params: dict) -> mjx.Model:
        """The MJX model of an episode whose drawn fields are ``params`` (the model itself by
        default: a task that draws nothing in its model)."""
        return self.mjx_model
