"""``mujoco.mjx``, imported without the "Failed to import warp" line that MJX's optional Warp probe
prints on stdout where Warp is absent: these tasks use MJX's JAX backend, and a line on stdout
breaks every ``--json`` output. The probe runs once per process (a later import is plain)."""

from __future__ import annotations

import contextlib
import io

with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx

__all__ = ["mjx"]
