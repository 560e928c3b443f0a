"""The base of every task's options: a frozen dataclass whose fields declare their checks
(:func:`choice`, :func:`positive`, :func:`value_range`, ...), and :func:`build_config`
(task defaults + user overrides -> validated options). Imports no physics."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

from envs.validation import check_positive_int, check_range, did_you_mean

# The declared checks run kind by kind in this order (fields of one kind in their order), so
# a config's errors read in the same order whatever the task.
_ORDER = ("choice", "flag", "positive_int", "positive", "nonnegative", "vector", "range")


def is_number(value: Any) -> bool:
    """A finite int or float (bools refused)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _declare(default: Any, kind: str, check: Callable[[str, Any], Any]) -> Any:
    """A dataclass field whose value ``check(name, value)`` validates: it returns the value the
    options keep (e.g. a float tuple) or raises a ValueError with the message."""
    return dataclasses.field(default=default, metadata={"kind": kind, "check": check})


def _refuse(name: str, what: str, value: Any) -> ValueError:
    return ValueError(f"{name} must be {what}, got {value!r}")


def choice(default: Any, allowed: tuple | dict) -> Any:
    """One of ``allowed``; a dict maps each value to the words the error shows beside it."""
    labels = allowed if isinstance(allowed, dict) else {}
    values = tuple(allowed)
    shown = [f"{v!r} ({labels[v]})" if v in labels else repr(v) for v in values]
    what = shown[0] if len(shown) == 1 else ", ".join(shown[:-1]) + " or " + shown[-1]

    def check(name, v):
        if v in values and not isinstance(v, bool):
            return v
        raise _refuse(name, what, v)

    return _declare(default, "choice", check)


def flag(default: bool) -> Any:
    """``True`` or ``False``."""

    def check(name, v):
        if isinstance(v, bool):
            return v
        raise _refuse(name, "true or false", v)

    return _declare(default, "flag", check)


def positive_int(default: int) -> Any:
    """An int > 0."""
    return _declare(default, "positive_int", check_positive_int)


def positive(default: float) -> Any:
    """A finite number > 0."""

    def check(name, v):
        if is_number(v) and v > 0:
            return v
        raise _refuse(name, "a positive finite number", v)

    return _declare(default, "positive", check)


def nonnegative(default: float) -> Any:
    """A finite number >= 0."""

    def check(name, v):
        if is_number(v) and v >= 0:
            return v
        raise _refuse(name, "a finite number >= 0", v)

    return _declare(default, "nonnegative", check)


def vector(default: tuple, what: str | None = None, nonzero: bool = False) -> Any:
    """``len(default)`` finite numbers (a tuple or a list), kept as a tuple of floats; with
    ``nonzero``, not all zero. ``what``: the error's description of the value."""
    size = len(default)
    what = what or f"{size} finite numbers"

    def check(name, v):
        ok = isinstance(v, (tuple, list)) and len(v) == size and all(is_number(x) for x in v)
        if ok and (not nonzero or math.hypot(*v) > 1e-6):
            return tuple(float(x) for x in v)
        raise _refuse(name, what, v)

    return _declare(default, "vector", check)


def value_range(default: tuple, low: float) -> Any:
    """A pair ``(lo, hi)`` of finite numbers with ``low <= lo <= hi``
    (:func:`envs.validation.check_range`), kept as a tuple of floats."""
    return _declare(default, "range", lambda name, v: check_range(name, v, low=low))


class TaskOptions:
    """Base of a task's options dataclass: :meth:`validated` runs the checks its fields declare,
    then the task's own rules (:meth:`own_errors`), and reports every error at once."""

    def own_errors(self, checked: dict) -> list[str]:
        """The messages of the task's own rules, those no field declaration states. ``checked``:
        field name -> kept value, for the declared fields whose check passed."""
        return []

    def kept(self, checked: dict) -> dict:
        """The values the validated options keep (``checked``, or the task's own forms of them)."""
        return checked

    def validated(self):
        """These options with the values their checks keep; a ValueError listing every error."""
        declared = [f for f in dataclasses.fields(self) if "check" in f.metadata]
        declared.sort(key=lambda f: _ORDER.index(f.metadata["kind"]))
        checked, errors = {}, []
        for f in declared:
            try:
                checked[f.name] = f.metadata["check"](f.name, getattr(self, f.name))
            except ValueError as e:
                errors.append(str(e))
        errors += self.own_errors(checked)
        if errors:
            raise ValueError("invalid task config: " + "; ".join(errors))
        return dataclasses.replace(self, **self.kept(checked))


def build_config(cls: type, defaults: dict, overrides: dict) -> Any:
    """A validated config of ``cls`` from task defaults and user overrides."""
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = [k for k in overrides if k not in fields]
    if unknown:
        raise ValueError(
            "unknown task option(s): "
            + ", ".join(f"{k!r}{did_you_mean(k, fields)}" for k in unknown)
            + f"; valid: {', '.join(sorted(fields))}"
        )
    return cls(**{**defaults, **overrides}).validated()
