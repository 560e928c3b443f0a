"""Checks of values shared by the tasks and the library: one clear error naming the value
and what is allowed (did-you-mean for names, ranges, positive sizes, seeds)."""

from __future__ import annotations

import difflib
import math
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


INT32 = (-2**31, 2**31 - 1)


def check_seeds(first: int, count: int, what: str = "train.seed") -> None:
    """Refuses seeds ``first .. first + count - 1`` that do not fit the int32 a PRNG key is made from."""
    last = first + count - 1
    if first < INT32[0] or last > INT32[1]:
        extra = f" with {count} seeds (up to {last})" if count > 1 else ""
        raise ValueError(f"{what}={first}{extra}: seeds must lie in {INT32[0]} .. {INT32[1]}")
