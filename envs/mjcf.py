"""Loading a task's packaged MJCF asset with the solver settings of its config."""

from __future__ import annotations

import importlib.resources

import mujoco


def load_model(package: str, asset: str, *, timestep: float, solver_iterations: int, ls_iterations: int) -> mujoco.MjModel:
    """``package/assets/asset`` (an installed package resource) with ``opt`` set from the task."""
    xml = importlib.resources.files(package).joinpath("assets", asset).read_text()
    model = mujoco.MjModel.from_xml_string(xml)
    model.opt.timestep = timestep
    model.opt.iterations = solver_iterations
    model.opt.ls_iterations = ls_iterations
    return model
