"""Baseline controllers: pure ``jnp`` functions ``f(obs, params) -> action``.

The controller ``f`` of the Residual Policy Learning report's eq. 7.

A :class:`Controller` bundles the function with its default parameters (a pytree), the
ranges of its tunable scalar parameters (:mod:`rpl_jax.controller_params` validates,
projects and learns them), the env overrides that define its setting (FetchPushSlippery is the
push controller on a 0.1-friction table), and an optional per-env state for controllers
with memory (``init_state`` / ``step``). Stateless controllers have the empty state ``()``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

import jax
import jax.numpy as jnp


@dataclasses.dataclass(frozen=True)
class Controller:
    """A baseline policy for ONE env (vmap it for a batch).

    Attributes:
      name: registry name.
      fn: ``fn(obs, params, differentiable) -> action`` for stateless controllers, or
        ``fn(obs, params, differentiable, cstate, key) -> (action, cstate)`` if ``stateful``.
      params: default parameter pytree (gains, thresholds...).
      ranges: ``{name: (low, high)}`` of the tunable top-level scalar entries of ``params``
        (user overrides, joint training and gradient tuning act on these only; the others,
        e.g. link lengths or a sign, stay fixed).
      env_overrides: task config overrides that define the controller's setting.
      stateful: whether ``fn`` carries state.
      init_state_fn: ``() -> cstate`` for stateful controllers.
      differentiable: replace hard phase switches with smooth sigmoid gates.
    """

    name: str
    fn: Callable[..., Any]
    params: Any
    ranges: dict = dataclasses.field(default_factory=dict)
    env_overrides: dict = dataclasses.field(default_factory=dict)
    stateful: bool = False
    init_state_fn: Callable[[], Any] | None = None
    differentiable: bool = False

    def __post_init__(self):
        # A tunable parameter needs a range of positive width holding its default: the
        # optimisers step in shares of the width (controller_params.to_unit), 0 would divide by 0.
        errors = []
        for k, r in self.ranges.items():
            try:
                low, high = (float(b) for b in r)
            except (TypeError, ValueError):
                errors.append(f"{k}: range {r!r} is not a pair (low, high) of numbers")
                continue
            if not (math.isfinite(low) and math.isfinite(high) and low < high):
                errors.append(f"{k}: range {r!r} needs finite bounds with low < high")
            elif not isinstance(self.params, dict) or k not in self.params:
                errors.append(f"{k}: has a range but is not a top-level entry of params")
            elif _concrete(self.params[k]) and not low <= float(self.params[k]) <= high:
                errors.append(f"{k}: default {self.params[k]!r} is outside its range [{low}, {high}]")
        if errors:
            raise ValueError(f"controller {self.name!r}: " + "; ".join(errors))

    def with_differentiable(self, flag: bool = True) -> "Controller":
        return dataclasses.replace(self, differentiable=bool(flag))

    def following(self, env: Any) -> "Controller":
        """This controller with the entries of ``params`` that ``env`` fixes (its
        ``controller_params``, e.g. the pusher's designed push duration) set to ``env``'s
        values, so a task option reaches the controller that designs against it."""
        fixed = {k: v for k, v in getattr(env, "controller_params", {}).items()
                 if isinstance(self.params, dict) and k in self.params}
        return dataclasses.replace(self, params={**self.params, **fixed}) if fixed else self

    def init_state(self) -> Any:
        return self.init_state_fn() if self.stateful else ()

    def __call__(self, obs: Any, params: Any = None) -> jax.Array:
        """Stateless action for one env."""
        if self.stateful:
            raise TypeError(f"controller {self.name!r} is stateful: use .step(...)")
        return self.fn(obs, self.params if params is None else params, self.differentiable)

    def step(self, obs: Any, cstate: Any, key: jax.Array, params: Any = None):
        """General form for one env: ``(action, new_cstate)``."""
        p = self.params if params is None else params
        if self.stateful:
            return self.fn(obs, p, self.differentiable, cstate, key)
        return self.fn(obs, p, self.differentiable), cstate


def _concrete(x: Any) -> bool:
    """Whether ``x`` has a value now (a traced ``phi`` bound inside ``jit`` has none: it is
    projected into its range by the learner, not checked here)."""
    try:
        float(x)
    except (TypeError, jax.errors.ConcretizationTypeError):
        return False
    return True


def gate(x: jax.Array, differentiable: bool, temperature: float = 0.005) -> jax.Array:
    """Soft or hard step ``1[x > 0]``: sigmoid(x / temperature) when differentiable."""
    if differentiable:
        return jax.nn.sigmoid(x / temperature)
    return (x > 0).astype(jnp.result_type(x, jnp.float32))
