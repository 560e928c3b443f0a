"""FetchPickAndPlace: grasp the push scene's 5 cm box and carry it to a goal, half of them in
the air (fingers driven by ``grip``)."""

from __future__ import annotations

from envs.fetch.base import FetchBase
from envs.fetch.options import PICK_AND_PLACE as DEFAULTS, FetchConfig
from envs.options import build_config


class FetchPickAndPlace(FetchBase):
    ASSET = "pick.xml"
    HAS_OBJECT = True

    def __init__(self, **overrides):
        super().__init__(build_config(FetchConfig, DEFAULTS, overrides))
