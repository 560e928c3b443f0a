"""FetchReach: move the gripper to a goal in a 3-D box (no object, gripper blocked)."""

from __future__ import annotations

from envs.fetch.base import FetchBase
from envs.fetch.options import REACH as DEFAULTS, FetchConfig
from envs.options import build_config


class FetchReach(FetchBase):
    ASSET = "reach.xml"
    HAS_OBJECT = False

    def __init__(self, **overrides):
        super().__init__(build_config(FetchConfig, DEFAULTS, overrides))
