"""FetchSlide: slide a puck to a goal beyond the gripper's reach (gripper blocked closed).

The puck is a cylinder (radius 0.025 = ``size``, half-height 0.02, 2 kg) on a long table with
friction 0.1; goals lie 0.1 to 0.7 m ahead of the initial gripper in x, most of them past
``grip_x``'s limit (x <= 1.50, see assets/slide.xml), so the puck must be struck and left to
slide, as in Fetch.
"""

from __future__ import annotations

from envs.fetch.base import FetchBase
from envs.fetch.options import SLIDE as DEFAULTS, FetchConfig
from envs.options import build_config


class FetchSlide(FetchBase):
    ASSET = "slide.xml"
    HAS_OBJECT = True
    OBJECT_OBS_DZ = -0.0065  # the real puck rests 6.5 mm deep in the real table (observed z 0.4135)

    def __init__(self, **overrides):
        super().__init__(build_config(FetchConfig, DEFAULTS, overrides))
