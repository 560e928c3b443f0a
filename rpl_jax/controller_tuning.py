"""Gradient tuning of a controller's parameters ``phi`` through the simulator (no learner).

The task loss of ``phi`` is the final goal distance ``||achieved_goal - desired_goal||`` after
``steps`` control steps of the ``differentiable=True`` controller alone (sigmoid gates),
averaged over randomised episodes (one reset key each, ``vmap``). Its gradient is the
analytic policy gradient through the physics. It is computed in FORWARD mode (``jacfwd``:
one tangent per parameter): MJX's constraint solver is a ``lax.while_loop`` when
``opt.iterations > 1``, which reverse mode cannot differentiate, and controllers have few
parameters. :func:`finite_difference` gives the central-difference estimate on the same
episodes for comparison. :func:`tune` runs projected Adam on ``phi``.

Through contact the analytic gradient can be useless: the per-episode loss jumps where a
contact starts or a phase gate flips, and the derivative of each episode says nothing about
the slope of their mean. :func:`smoothed_value_and_grad_fn` is the zeroth-order alternative
with the same signature: the gradient of the loss smoothed by a Gaussian in the parameters
(antithetic pairs, the same episodes on both sides of each pair), through the DEPLOYED
controller (hard gates), so what it tunes is what runs.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax

from envs.controller import Controller
from envs.env import Env
from rpl_jax.controller_params import bind, from_unit, initial_phi, to_unit, unit_grads


def episode_loss_fn(env: Env, controller: Controller, steps: int,
                    differentiable: bool = True) -> Callable[[dict, jax.Array], jax.Array]:
    """``loss(phi, key) -> []``: final goal distance of ONE episode reset from ``key``, with the
    controller's sigmoid gates (``differentiable``) or its deployed hard ones."""
    ctrl = controller.with_differentiable(differentiable)

    def loss(phi: dict, key: jax.Array) -> jax.Array:
        k_reset, k_ctrl = jax.random.split(key)
        policy = bind(ctrl, phi)

        def step(carry, k):
            state, cstate = carry
            action, cstate = policy.step(state.obs, cstate, k)
            return (env.step(state, action), cstate), None

        carry = (env.reset(k_reset), ctrl.init_state())
        (state, _), _ = jax.lax.scan(step, carry, jax.random.split(k_ctrl, steps))
        obs = state.obs
        return jnp.sqrt(jnp.sum(jnp.square(obs["achieved_goal"] - obs["desired_goal"])) + 1e-12)

    return loss


def batch_loss_fn(env: Env, controller: Controller, steps: int,
                  differentiable: bool = True) -> Callable[[dict, jax.Array], jax.Array]:
    """``loss(phi, keys [E]) -> []``: the mean of :func:`episode_loss_fn` over episodes."""
    one = episode_loss_fn(env, controller, steps, differentiable)
    return lambda phi, keys: jnp.mean(jax.vmap(one, in_axes=(None, 0))(phi, keys))


def value_and_grad_fn(env: Env, controller: Controller, steps: int, names=None) -> Callable:
    """Jitted ``(phi, keys [E]) -> (loss [], grads {name: []})`` in forward mode over
    ``names`` only (default: every tunable parameter; one tangent each); the other entries of
    ``phi`` get a zero gradient, so Adam leaves them where they are."""
    loss = batch_loss_fn(env, controller, steps)
    names = sorted(controller.ranges) if names is None else sorted(names)

    def both(sub, rest, keys):
        value = loss({**rest, **sub}, keys)
        return value, value

    def value_and_grad(phi, keys):
        sub = {k: phi[k] for k in names}
        rest = {k: v for k, v in phi.items() if k not in sub}
        grads, value = jax.jacfwd(both, has_aux=True)(sub, rest, keys)
        return value, {**{k: jnp.zeros_like(v) for k, v in rest.items()}, **grads}

    return jax.jit(value_and_grad)


def smoothed_value_and_grad_fn(env: Env, controller: Controller, steps: int, names=None, *,
                               sigma: float = 0.05, pairs: int = 4) -> Callable:
    """Jitted ``(phi, keys [E]) -> (loss [], grads {name: []})``, like :func:`value_and_grad_fn`,
    but the gradient is :func:`smoothed_estimator`'s zeroth-order estimate, where each ``L`` is
    the mean final distance over the SAME episodes ``keys`` (common random numbers: the
    episodes' own spread cancels in each difference) with the deployed controller."""
    loss = batch_loss_fn(env, controller, steps, differentiable=False)
    names = sorted(controller.ranges) if names is None else sorted(names)
    return smoothed_estimator(loss, {k: controller.ranges[k] for k in names}, sigma=sigma, pairs=pairs)


def reflect(x: jax.Array, low: jax.Array, high: jax.Array) -> jax.Array:
    """``x`` mirrored back into ``[low, high]`` at the bound it crossed (then clipped, for a
    step of more than one range)."""
    x = jnp.where(x < low, 2.0 * low - x, x)
    x = jnp.where(x > high, 2.0 * high - x, x)
    return jnp.clip(x, low, high)


def smoothed_estimator(loss: Callable[[dict, jax.Array], jax.Array], ranges: dict, *,
                       sigma: float = 0.05, pairs: int = 4) -> Callable:
    """Jitted ``(phi, keys) -> (loss(phi, keys), grads {name: []})``: the zeroth-order estimate
    of ``grad E_u[L(phi + sigma * range * u)]``, ``u ~ N(0, I)`` over the names of ``ranges``,
    from ``pairs`` antithetic pairs: ``mean_i (L(+u_i) - L(-u_i)) / (2 sigma range) * u_i``, all
    ``L`` on the same ``keys``. ``sigma`` is a share of each parameter's range. A perturbed value
    outside its range is MIRRORED back in (:func:`reflect`), not clipped: the smoothing is then
    of the loss extended by symmetry across the bound. Every parameter's effect enters the other
    parameters' estimates as cross-term noise (``diff * u_j``); for a parameter pinned on its
    bound, mirrored pairs cancel that noise, where clipped ones (``+u`` moves it inward, ``-u``
    leaves it on the bound, or the reverse) kept half of it, though the parameter cannot move,
    and often from the direction the loss is steepest in (FetchPushSlippery's ``push_gain``).
    The directions ``u`` come from ``keys[0]``, so a fresh batch of episodes gets fresh
    directions. Names outside ``ranges`` get a 0 gradient. Costs ``2 * pairs + 1`` calls of
    ``loss``, vmapped together."""
    if not 0 < sigma <= 0.5:
        raise ValueError(f"sigma must be in (0, 0.5] (a share of each parameter's range), got {sigma!r}")
    if isinstance(pairs, bool) or not isinstance(pairs, int) or pairs < 1:
        raise ValueError(f"pairs must be an integer >= 1, got {pairs!r}")
    names = sorted(ranges)
    width = jnp.asarray([ranges[k][1] - ranges[k][0] for k in names], jnp.float32)
    low = jnp.asarray([ranges[k][0] for k in names], jnp.float32)
    high = jnp.asarray([ranges[k][1] for k in names], jnp.float32)

    def value_and_grad(phi, keys):
        u = jax.random.normal(jax.random.fold_in(keys[0], 0x7E5), (pairs, len(names)))
        x = jnp.stack([phi[k] for k in names]).astype(jnp.float32)
        offsets = jnp.concatenate([jnp.zeros((1, len(names))), u, -u]) * (sigma * width)
        points = reflect(x + offsets, low, high)  # [1 + 2 pairs, P]
        batch = {**phi, **{k: points[:, j] for j, k in enumerate(names)}}
        axes = {k: (0 if k in names else None) for k in phi}
        losses = jax.vmap(loss, in_axes=(axes, None))(batch, keys)
        diff = losses[1:1 + pairs] - losses[1 + pairs:]
        g = jnp.mean(diff[:, None] * u, axis=0) / (2.0 * sigma * width)
        grads = {k: jnp.zeros_like(v) for k, v in phi.items()}
        grads.update({k: g[j] for j, k in enumerate(names)})
        return losses[0], grads

    return jax.jit(value_and_grad)


def finite_difference(loss: Callable, phi: dict, keys: jax.Array, rel_step: float, ranges: dict,
                      names) -> dict[str, float]:
    """Central differences of ``loss(phi, keys) -> []`` (jitted; e.g. the value of
    :func:`value_and_grad_fn`, so nothing new compiles) for each of ``names``, step
    ``rel_step * (high - low)``, on the SAME episodes. ``{name: float}``."""
    out = {}
    for name in names:
        h = rel_step * (ranges[name][1] - ranges[name][0])
        plus = float(loss({**phi, name: phi[name] + h}, keys))
        minus = float(loss({**phi, name: phi[name] - h}, keys))
        out[name] = (plus - minus) / (2.0 * h)
    return out


def compare(analytic: dict, numeric: dict) -> dict:
    """Per parameter ``{analytic, finite_difference, rel_error}`` and the vector cosine."""
    names = sorted(analytic)
    a = np.array([float(analytic[k]) for k in names])
    f = np.array([float(numeric[k]) for k in names])
    per = {k: {"analytic": float(x), "finite_difference": float(y),
               "rel_error": float(abs(x - y) / max(abs(y), 1e-12))} for k, x, y in zip(names, a, f)}
    denom = np.linalg.norm(a) * np.linalg.norm(f)
    cosine = float(a @ f / denom) if denom > 0 else float("nan")
    return {"per_parameter": per, "cosine": cosine}


def tune(grad_fn: Callable, controller: Controller, *, episodes: int, iters: int, lr: float, key: jax.Array,
         log: Callable[[int, float, dict], None] | None = None) -> tuple[dict, list[float]]:
    """Projected Adam on ``phi`` from the controller's defaults with ``grad_fn`` (a
    :func:`value_and_grad_fn` or :func:`smoothed_value_and_grad_fn` of this controller); fresh
    episodes every iteration. Adam runs on each parameter's share of its range,
    ``(phi - low) / (high - low)``, so ``lr`` is a share of the range per step whatever the
    units (a gain of range 2 and a distance of range 0.08 move alike). Returns
    ``(phi {name: float}, [loss of each iteration's phi, before its step])``."""
    opt = optax.adam(lr)
    phi = initial_phi(controller)
    unit = to_unit(phi, controller.ranges)
    opt_state = opt.init(unit)
    history = []
    for i in range(iters):
        value, grads = grad_fn(phi, jax.random.split(jax.random.fold_in(key, i), episodes))
        updates, opt_state = opt.update(unit_grads(grads, controller.ranges), opt_state, unit)
        moved = from_unit(optax.apply_updates(unit, updates), controller.ranges)
        # Adam's step is exactly 0 where every gradient so far was 0 (the untuned names): keep
        # those bit for bit instead of round-tripping them through the unit coordinates.
        phi = {k: jnp.where(updates[k] == 0, phi[k], moved[k]) for k in phi}
        unit = to_unit(phi, controller.ranges)
        history.append(float(value))
        if log is not None:
            log(i, float(value), {k: float(v) for k, v in phi.items()})
    return {k: float(v) for k, v in phi.items()}, history
