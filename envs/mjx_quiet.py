"""``mujoco.mjx``, imported without the lines its optional Warp backend prints on stdout.

mujoco-mjx probes for NVIDIA Warp when it is first imported and prints "Failed to import
warp: ..." on stdout where Warp is absent. These tasks run on MJX's JAX backend and never use
Warp, and a line on stdout breaks every ``--json`` output, so the tasks import MJX through
this module, which captures the probe's stdout. The probe runs once per process: where
something imported ``mujoco.mjx`` before, this is a plain import.
"""

from __future__ import annotations

import contextlib
import io

with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx

__all__ = ["mjx"]
