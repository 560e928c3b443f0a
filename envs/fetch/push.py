"""FetchPush: push a 5 cm box to a goal on the table (gripper blocked closed)."""

from __future__ import annotations

from envs.fetch.base import FetchBase
from envs.fetch.options import PUSH as DEFAULTS, FetchConfig
from envs.options import build_config


class FetchPush(FetchBase):
    ASSET = "push.xml"
    HAS_OBJECT = True

    def __init__(self, **overrides):
        super().__init__(build_config(FetchConfig, DEFAULTS, overrides))
