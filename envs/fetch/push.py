"""FetchPush: push a 5 cm box to a goal on the table (gripper blocked closed)."""

from __future__ import annotations

from envs.fetch.base import FetchBase, FetchConfig, build_config

DEFAULTS = dict(block_gripper=True, initial_gripper=(1.3455, 0.7490, 0.4136), obj_range=0.15, target_range=0.15)


class FetchPush(FetchBase):
    ASSET = "push.xml"
    HAS_OBJECT = True

    def __init__(self, **overrides):
        super().__init__(build_config(FetchConfig, DEFAULTS, overrides))
