"""Task registry: ``make(name, **overrides)``, ``names()``, and each task's controllers.

Tasks register lazily (by module path) so that importing ``envs`` compiles nothing. Each
shipped task's options live in a module that imports no physics (``envs/*/options.py``), so
that :func:`check_options` validates a config's ``env.overrides`` without MuJoCo or MJX.
"""

from __future__ import annotations

import importlib
from typing import Any, Callable

from envs.options import build_config
from envs.validation import unknown_name_error

# name -> "module:factory"; the factory takes the keyword overrides and returns an Env.
_TASKS: dict[str, str] = {
    "FetchReach": "envs.fetch.reach:FetchReach",
    "FetchPush": "envs.fetch.push:FetchPush",
    "FetchSlide": "envs.fetch.slide:FetchSlide",
    "FetchPickAndPlace": "envs.fetch.pick_and_place:FetchPickAndPlace",
    "ScrewCap": "envs.screw.task:ScrewCap",
    "ScrewCapTighten": "envs.screw.task:ScrewCapTighten",
    "PusherPolicy1": "envs.pusher.task:PusherPolicy1",
    "PusherPolicy2": "envs.pusher.task:PusherPolicy2",
    "NutAssembly": "envs.nut.task:NutAssembly",
    "PegInHole": "envs.peg.task:PegInHole",
}

# name -> module whose TASKS maps it to (options dataclass, defaults): light, for check_options.
_OPTIONS: dict[str, str] = {
    **dict.fromkeys(("FetchReach", "FetchPush", "FetchSlide", "FetchPickAndPlace"), "envs.fetch.options"),
    **dict.fromkeys(("ScrewCap", "ScrewCapTighten"), "envs.screw.options"),
    **dict.fromkeys(("PusherPolicy1", "PusherPolicy2"), "envs.pusher.options"),
    "NutAssembly": "envs.nut.options",
    "PegInHole": "envs.peg.options",
}

# env name -> controller name -> "module:factory"; factory() returns a Controller.
_PUSHER_CONTROLLERS = {
    "baseline": "envs.pusher.controllers:pusher_baseline",
    "feedback": "envs.pusher.controllers:pusher_feedback",
}
_CONTROLLERS: dict[str, dict[str, str]] = {
    "FetchReach": {"p": "envs.fetch.controllers:reach_p"},
    "FetchPush": {
        "imperfect": "envs.fetch.controllers:push_imperfect",
        "slippery": "envs.fetch.controllers:push_slippery",
    },
    "FetchSlide": {
        "slap": "envs.fetch.controllers_slide_pick:slide_slap",
        "slap_tuned": "envs.fetch.controllers_slide_pick:slide_slap_tuned",
        "friction": "envs.fetch.controllers_slide_pick:slide_friction",
    },
    "FetchPickAndPlace": {
        "perfect": "envs.fetch.controllers_slide_pick:pick_perfect",
        "sticky": "envs.fetch.controllers_slide_pick:pick_sticky",
    },
    "ScrewCap": {"constant": "envs.screw.controllers:unscrew_constant", "pd": "envs.screw.controllers:unscrew_pd"},
    "ScrewCapTighten": {
        "constant": "envs.screw.controllers:tighten_constant",
        "pd": "envs.screw.controllers:tighten_pd",
    },
    "PusherPolicy1": _PUSHER_CONTROLLERS,
    "PusherPolicy2": _PUSHER_CONTROLLERS,
    "NutAssembly": {"state_machine": "envs.nut.controllers:nut_state_machine"},
    "PegInHole": {"keyframes": "envs.peg.controllers:peg_keyframes"},
}


BUILTIN = tuple(sorted(_TASKS))
"""The tasks this package ships; :func:`names` also lists those added with :func:`register`."""


def register(name: str, target: str, controllers: dict[str, str] | None = None) -> None:
    """Adds a task (``"module:factory"``) and optionally its controllers (its options are
    checked by building it)."""
    _TASKS[name] = target
    _OPTIONS.pop(name, None)
    if controllers:
        _CONTROLLERS.setdefault(name, {}).update(controllers)


def names() -> list[str]:
    return sorted(_TASKS)


def controller_names(env_name: str) -> list[str]:
    check_name(env_name)
    return sorted(_CONTROLLERS.get(env_name, {}))


def check_name(name: str) -> None:
    if name not in _TASKS:
        raise unknown_name_error("env", name, _TASKS)


def _load(target: str) -> Callable[..., Any]:
    module, attr = target.split(":")
    return getattr(importlib.import_module(module), attr)


def make(name: str, **overrides: Any):
    """Builds task ``name`` with its config fields overridden (validated before any tracing)."""
    check_name(name)
    return _load(_TASKS[name])(**overrides)


def check_options(name: str, overrides: dict) -> None:
    """Validates task options as ``make(name, **overrides)`` does, without building the task:
    the same ``ValueError`` for an unknown option or a bad value. A shipped task's options are
    checked by its light options module (no MuJoCo or MJX); a task registered at run time
    is built."""
    check_name(name)
    if name not in _OPTIONS:
        make(name, **overrides)
        return
    cls, defaults = importlib.import_module(_OPTIONS[name]).TASKS[name]
    build_config(cls, defaults, overrides)


def make_controller(env_name: str, name: str):
    """Returns the named baseline :class:`~envs.controller.Controller` of ``env_name``."""
    check_name(env_name)
    table = _CONTROLLERS.get(env_name, {})
    if name not in table:
        raise unknown_name_error(f"controller for {env_name}", name, table)
    return _load(table[name])()


def make_with_controller(env_name: str, controller: str | None, **overrides: Any):
    """``(env, controller)`` where the controller's env overrides (e.g. a slippery table)
    are applied under the user's own overrides, and the controller follows the env's
    ``controller_params`` (:meth:`envs.controller.Controller.following`)."""
    ctrl = make_controller(env_name, controller) if controller else None
    merged = dict(ctrl.env_overrides) if ctrl else {}
    merged.update(overrides)
    env = make(env_name, **merged)
    return env, (ctrl.following(env) if ctrl else None)
