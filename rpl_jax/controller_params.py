"""Tunable controller parameters ``phi``: validation, projection and binding.

A controller's tunable parameters are the top-level scalar entries of ``Controller.params``
named in ``Controller.ranges`` (``{name: (low, high)}``). ``phi`` is always the dict
``{name: float32 scalar}`` over exactly those names; the other entries of ``params`` stay
fixed. User overrides (``env.controller_params``) are checked by :func:`param_errors` (unknown
names with a did-you-mean, non-numbers, values outside their range: every problem at once)
before anything is traced; learned values are kept in range by :func:`project`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

import jax.numpy as jnp
import numpy as np

from envs.controller import Controller
from envs.validation import did_you_mean


def param_errors(controller: Controller, values: Mapping[str, Any]) -> list[str]:
    """Every problem of ``values`` (``{name: number}``) as overrides of ``controller``."""
    ranges = controller.ranges
    tunable = ", ".join(sorted(ranges)) or "(none)"
    if not isinstance(values, Mapping):
        return [f"expected a mapping of parameter names to numbers, got {type(values).__name__} {values!r}; "
                f"tunable: {tunable}"]
    errors = []
    for name, value in values.items():
        if name not in ranges:
            errors.append(f"unknown parameter {name!r} of controller {controller.name!r}"
                          f"{did_you_mean(name, ranges)}; tunable: {tunable}")
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            errors.append(f"{name}: expected a finite number, got {value!r}")
            continue
        low, high = ranges[name]
        if not _f32(low) <= _f32(value) <= _f32(high):  # phi is float32: a bound read back from it is in range
            errors.append(f"{name}: {value!r} is outside its range [{low}, {high}]")
    return errors


def _f32(x) -> float:
    return float(np.float32(x))


def check_params(controller: Controller, values: Mapping[str, Any]) -> dict[str, float]:
    """``values`` as floats, clipped into their ranges (a learned or tuned ``phi`` is float32,
    so a parameter at a bound comes back as e.g. 0.019999999552965164 for 0.02: equal in
    float32, accepted, and returned as the bound); ONE ``ValueError`` listing every problem
    otherwise."""
    errors = param_errors(controller, values)
    if errors:
        raise ValueError(f"{len(errors)} controller parameter error(s):\n  " + "\n  ".join(errors))
    ranges = controller.ranges
    return {k: min(max(float(v), ranges[k][0]), ranges[k][1]) for k, v in values.items()}


def with_params(controller: Controller, values: Mapping[str, Any]) -> Controller:
    """A copy of ``controller`` whose default params take the validated ``values``."""
    return dataclasses.replace(controller, params={**controller.params, **check_params(controller, values)})


def initial_phi(controller: Controller) -> dict[str, jnp.ndarray]:
    """``phi`` at the controller's defaults: ``{name: float32 []}`` over ``controller.ranges``."""
    return {k: jnp.asarray(controller.params[k], jnp.float32) for k in sorted(controller.ranges)}


def project(phi: Mapping[str, Any], ranges: Mapping[str, tuple]) -> dict:
    """``phi`` clipped into its ranges (leaves keep their shapes: scalars or a leading batch)."""
    return {k: jnp.clip(v, ranges[k][0], ranges[k][1]) for k, v in phi.items()}


def to_unit(phi: Mapping[str, Any], ranges: Mapping[str, tuple]) -> dict:
    """Each parameter's share of its range, ``(phi - low) / (high - low)``: the coordinates the
    optimisers step in, so one learning rate suits a gain of range 2 and a distance of range
    0.08 alike (a step of ``lr`` moves any parameter by ``lr`` of its range)."""
    return {k: (v - ranges[k][0]) / (ranges[k][1] - ranges[k][0]) for k, v in phi.items()}


def from_unit(unit: Mapping[str, Any], ranges: Mapping[str, tuple]) -> dict:
    """The inverse of :func:`to_unit`, clipped into the ranges."""
    return project({k: ranges[k][0] + v * (ranges[k][1] - ranges[k][0]) for k, v in unit.items()}, ranges)


def unit_grads(grads: Mapping[str, Any], ranges: Mapping[str, tuple]) -> dict:
    """Gradients in ``phi`` as gradients in :func:`to_unit` coordinates (chain rule: times the width)."""
    return {k: g * (ranges[k][1] - ranges[k][0]) for k, g in grads.items()}


def bind(controller: Controller, phi: Mapping[str, Any]) -> Controller:
    """``controller`` acting with ``phi`` (possibly traced) in place of its defaults."""
    return dataclasses.replace(controller, params={**controller.params, **phi})
