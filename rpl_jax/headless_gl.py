"""Choosing and checking MuJoCo's OpenGL backend for headless (display-less) rendering.

MuJoCo binds its GL backend when ``mujoco`` is first imported, from ``MUJOCO_GL``. The render
command calls :func:`select_backend` before anything imports mujoco (this module imports it
only inside :func:`check_backend`), then :func:`check_backend` before compiling anything.
"""

from __future__ import annotations

import os
import sys

DEFAULT_BACKEND = "egl"
INSTALL_HINT = (
    "headless rendering needs EGL (Debian/Ubuntu: apt-get install -y libegl1 libegl-mesa0 "
    "libgl1-mesa-dri; then MUJOCO_GL=egl) or OSMesa (apt-get install -y libosmesa6; then "
    "MUJOCO_GL=osmesa), with MUJOCO_GL set before mujoco is imported"
)


class GLBackendError(ValueError):
    """No usable OpenGL backend (a ValueError, so the CLI reports it as one line, status 2)."""


def select_backend() -> str:
    """Sets ``MUJOCO_GL`` to EGL unless the user chose a backend or mujoco is already imported
    (its backend is then fixed); returns the value in effect ("" for mujoco's default)."""
    if "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", DEFAULT_BACKEND)
    return os.environ.get("MUJOCO_GL", "")


def check_backend() -> None:
    """Renders an empty 8x8 scene; raises :class:`GLBackendError` naming what to install."""
    try:
        import mujoco

        renderer = mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 8, 8)
        renderer.render()
        renderer.close()
    except Exception as e:  # import errors, missing libraries, no display: all the same to the user
        backend = os.environ.get("MUJOCO_GL", "")
        raise GLBackendError(
            f"no usable OpenGL backend (MUJOCO_GL={backend!r}): {type(e).__name__}: {e}; {INSTALL_HINT}"
        ) from e
