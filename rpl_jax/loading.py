"""A config file to a validated config and its built task, nothing compiled."""

from __future__ import annotations

import envs
from rpl_jax import config as config_lib


def make_task(env_cfg):
    """``(env, controller)`` of an env config section (``envs.make`` validates the options)."""
    return envs.make_with_controller(env_cfg.name, env_cfg.controller, **env_cfg.overrides)


def load_checked(path: str | None, overrides, saved: bool = False):
    """``(cfg, env, controller)``: the config validated with the task's own options (all
    errors in one ``ValueError``; the options are checked without building the task, see
    ``envs.check_options``), then the task built, nothing compiled. ``saved``: ``path`` is a
    run's resolved ``config.yaml`` (``rpl_jax.config.load``)."""
    def check_task(env_cfg):
        try:
            envs.check_options(env_cfg.name, env_cfg.overrides)
        except (ValueError, TypeError) as e:
            return str(e)
        return None

    cfg = config_lib.load(path, overrides, check_task=check_task, saved=saved)
    env, ctrl = make_task(cfg.env)
    return cfg, env, ctrl
