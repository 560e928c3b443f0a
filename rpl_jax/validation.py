"""Shared argument checking: one clear error naming the value and what is allowed."""

from __future__ import annotations

import argparse
import difflib
import math
import os
from typing import Any, Iterable


SHOWN_CHARS = 200
"""The longest echo of a value in an error message (:func:`shown`)."""


def shown(value: Any, limit: int = SHOWN_CHARS, quote: bool = True) -> str:
    """``repr(value)`` (``str`` with ``quote=False``) for an error message, cut to ``limit``
    characters and ``...`` so that a pasted blob or a huge list stays one readable line."""
    text = repr(value) if quote else str(value)
    return text if len(text) <= limit else text[:limit] + f"... ({len(text):,} characters)"


def did_you_mean(name: str, allowed: Iterable[str]) -> str:
    """``" (did you mean 'x'?)"`` for the closest allowed name, or ``""`` (also for a name too
    long to be a typo of one, which difflib would take long to compare)."""
    if len(str(name)) > 100:
        return ""
    close = difflib.get_close_matches(str(name), list(allowed), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def unknown_name_error(kind: str, name: str, allowed: Iterable[str]) -> ValueError:
    allowed = sorted(allowed)
    return ValueError(
        f"unknown {kind} {name!r}{did_you_mean(name, allowed)}; valid: {', '.join(allowed)}"
    )


def check_range(name: str, value: Any, *, low: float = 0.0, allow_equal: bool = True) -> tuple:
    """A ``(lo, hi)`` range of finite numbers with ``low <= lo <= hi``."""
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high) of numbers, got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if lo < low:
        raise ValueError(f"{name} must be >= {low} (got low {lo}); allowed: {low} <= low <= high")
    if hi < lo or (not allow_equal and hi == lo):
        raise ValueError(f"{name} must have low <= high, got {value!r}")
    return (lo, hi)


def check_positive_int(name: str, value: Any) -> int:
    """``value`` if it is an int > 0 (bools refused), else a ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return value


def positive_int_arg(text: str) -> int:
    """argparse ``type=`` for integers > 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer (> 0), got {value}")
    return value


def positive_float_arg(text: str) -> float:
    """argparse ``type=`` for finite numbers > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {value}")
    return value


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


INT32 = (-2**31, 2**31 - 1)


def check_seeds(first: int, count: int, what: str = "train.seed") -> None:
    """Refuses seeds ``first .. first + count - 1`` that do not fit the int32 a PRNG key is made from."""
    last = first + count - 1
    if first < INT32[0] or last > INT32[1]:
        extra = f" with {count} seeds (up to {last})" if count > 1 else ""
        raise ValueError(f"{what}={first}{extra}: seeds must lie in {INT32[0]} .. {INT32[1]}")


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


# The estimate of a policy's success that `rollout` and `eval` share: the same episodes, envs at
# once and seed give the same figure (a standard error of ~0.016 at 1,000 episodes, p = 0.5).
EPISODES, NUM_ENVS = 1000, 256


def add_estimate_args(p) -> None:
    """``--episodes``, ``--num-envs`` and ``--seed`` of the commands that estimate success."""
    p.add_argument("--episodes", type=positive_int_arg, default=EPISODES,
                   help=f"episodes to score (default {EPISODES})")
    p.add_argument("--num-envs", type=positive_int_arg, default=NUM_ENVS,
                   help=f"episodes simulated at once (default {NUM_ENVS}, at most --episodes)")
    p.add_argument("--seed", type=int, default=0, help="PRNG seed of the episodes (default 0)")
