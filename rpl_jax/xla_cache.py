"""A persistent XLA compilation cache for the command line.

Compiling a training epoch takes most of a short run's wall-clock (about 65 s of the 143 s
FetchPush RPL needed to reach 0.95 success on an H100, see benchmarks/RESULTS.md). With the
cache, a later run of the same program (the same config and sizes, a ``--resume``, another
seed count's identical pieces) loads the executables instead of compiling them. JAX keys
every entry by the program, the JAX / XLA version, the flags and the device, so a stale entry
is never used; old entries only take disk space.

Where (first match wins):

- ``JAX_COMPILATION_CACHE_DIR`` if set (JAX's own variable; left to JAX);
- ``RPL_JAX_XLA_CACHE``: a folder, or ``off`` / ``0`` / ``false`` / ``no`` for no cache;
- ``$XDG_CACHE_HOME/rpl_jax/xla``, else ``~/.cache/rpl_jax/xla``.

Only programs that took at least ``JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS`` (default
here 1 s) to compile are stored.
"""

from __future__ import annotations

import os
import sys
from typing import MutableMapping

OFF = ("off", "0", "false", "no")


def cache_dir(environ: MutableMapping[str, str] = os.environ) -> str | None:
    """The cache folder the rules above give, or None for no cache."""
    if environ.get("JAX_COMPILATION_CACHE_DIR"):
        return environ["JAX_COMPILATION_CACHE_DIR"]
    choice = environ.get("RPL_JAX_XLA_CACHE", "").strip()
    if choice.lower() in OFF:
        return None
    if choice:
        return os.path.expanduser(choice)
    base = environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "rpl_jax", "xla")


def enable(environ: MutableMapping[str, str] = os.environ) -> str | None:
    """Turns the cache on for this process (call before the first compile); returns its
    folder or None. Sets JAX's variables in ``environ`` and, when jax is already imported,
    its config too."""
    path = cache_dir(environ)
    if path is None:
        return None
    environ["JAX_COMPILATION_CACHE_DIR"] = path
    environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")
    jax = sys.modules.get("jax")
    if jax is not None and environ is os.environ:
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs",
                          float(environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"]))
    return path
