"""FetchPickAndPlace: grasp the push scene's 5 cm box and carry it to a goal, half of them in
the air (fingers driven by ``grip``)."""

from __future__ import annotations

from envs.fetch.base import FetchBase, FetchConfig, build_config

DEFAULTS = dict(
    block_gripper=False,
    initial_gripper=(1.3418, 0.7491, 0.5347),
    obj_range=0.15,
    target_range=0.15,
    target_in_the_air=True,
)


class FetchPickAndPlace(FetchBase):
    ASSET = "pick.xml"
    HAS_OBJECT = True

    def __init__(self, **overrides):
        super().__init__(build_config(FetchConfig, DEFAULTS, overrides))
