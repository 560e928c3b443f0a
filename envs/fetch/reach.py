"""FetchReach: move the gripper to a goal in a 3-D box (no object, gripper blocked)."""

from __future__ import annotations

from envs.fetch.base import FetchBase, FetchConfig, build_config

DEFAULTS = dict(block_gripper=True, initial_gripper=(1.3418, 0.7491, 0.5347), target_range=0.15)


class FetchReach(FetchBase):
    ASSET = "reach.xml"
    HAS_OBJECT = False

    def __init__(self, **overrides):
        super().__init__(build_config(FetchConfig, DEFAULTS, overrides))
