"""Checks of output paths, made before any work: a run directory that would overwrite
results, an output file under a file or where nothing can be written."""

from __future__ import annotations

import os


def _check_parents(path: str, flag: str) -> None:
    """The nearest existing ancestor of ``path`` must be a directory (the rest can be made)
    in which this process can create files: a probe file is made there and removed (a
    permission check alone passes root, and /proc or a read-only mount only fail on writing)."""
    import tempfile

    if not path:
        raise ValueError(f"{flag}: the path is empty")
    parent = os.path.dirname(os.path.abspath(path))
    while not os.path.lexists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise ValueError(f"{flag} {path}: {parent} is not a directory")
    try:
        with tempfile.NamedTemporaryFile(dir=parent, prefix=".rpl-jax-probe-"):
            pass
    except OSError as e:
        raise ValueError(f"{flag} {path}: cannot write in {parent} ({e.strerror or e})") from None


def check_new_dir(path: str, flag: str = "--out", hint: str = "") -> None:
    """Refuses, before any work, an output directory that would overwrite results or cannot be
    one: ``path`` must not exist, or be an empty directory whose parents are directories."""
    if os.path.isdir(path):
        if os.listdir(path):
            raise ValueError(f"{flag} {path}: the directory exists and is not empty (it would overwrite what is "
                             f"there){hint}; choose a new directory")
        return
    if os.path.lexists(path):
        raise ValueError(f"{flag} {path}: exists and is not a directory")
    _check_parents(path, flag)


def check_out_file(path: str, flag: str = "--out", *, replace: bool = False) -> None:
    """Refuses, before any work, an output file path that is a directory, lies under a file or
    where nothing can be written (missing parent directories are made when it is written),
    and, unless ``replace`` (an output that is remade each time), a file that exists."""
    if os.path.isdir(path):
        raise ValueError(f"{flag} {path}: is a directory; give a file name")
    if not replace and os.path.lexists(path):
        raise ValueError(f"{flag} {path}: the file exists (it would be overwritten); choose a new name or remove it")
    _check_parents(path, flag)
