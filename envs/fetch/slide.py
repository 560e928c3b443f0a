"""FetchSlide: slide a puck to a goal beyond the gripper's reach (gripper blocked closed).

The puck is a cylinder (radius 0.025 = ``size``, half-height 0.02, 2 kg) on a long table with
friction 0.1; goals lie 0.1 to 0.7 m ahead of the initial gripper in x, most of them past
``grip_x``'s limit (x <= 1.50, see assets/slide.xml), so the puck must be struck and left to
slide, as in Fetch.
"""

from __future__ import annotations

from envs.fetch.base import FetchBase, FetchConfig, build_config

DEFAULTS = dict(
    block_gripper=True,
    initial_gripper=(0.9927, 0.7490, 0.4127),  # the real robot base is moved back for Slide
    obj_range=0.1,
    target_range=0.3,
    target_offset=(0.4, 0.0, 0.0),
    friction_range=(0.1, 0.1),
    # With 4 Newton iterations the strike's contact impulse is far from converged (in C MuJoCo
    # too): the puck leaves spinning at 20-100 rad/s, tips and jumps; 8 converge.
    solver_iterations=8,
)


class FetchSlide(FetchBase):
    ASSET = "slide.xml"
    HAS_OBJECT = True
    OBJECT_OBS_DZ = -0.0065  # the real puck rests 6.5 mm deep in the real table (observed z 0.4135)

    def __init__(self, **overrides):
        super().__init__(build_config(FetchConfig, DEFAULTS, overrides))
