"""Joint training of the controller parameters ``phi`` with the residual (``algo.train_controller``).

The env action is ``a = clip(f(s; phi) + r, -1, 1)`` with ``r = pi_theta(x)`` the residual.
Design choice: the buffer keeps storing the RESIDUAL and the critic stays ``Q(x, r)``, the
value of adding ``r`` to the current controller (the classic RPL critic, unchanged). By the
deterministic policy gradient over the full policy ``mu(s) = clip(f(s; phi) + pi(s))``,
``dJ/dphi = E[dQ_env/da . dmu/dphi]``, and inside the clip ``dQ_env/da = dQ/dr`` (a change of
``f`` moves the env action exactly like the same change of ``r``). The controller loss is
therefore ``-mean_B min_i Q_i(x, r_eff)`` with the straight-through residual

    g = clip(f(s; phi) + c * sg(r), -1, 1),   r_eff = sg(r) + (g - sg(g)) / c

(``c``: ``algo.residual_scale``; the critic's action is in the learner's units) whose VALUE
is ``r`` (the critic is queried where the actor acts) and whose derivative in ``phi`` is
``dclip(f + c r)/dphi / c`` (zero where the action saturates). ``r`` is the deterministic
residual (SAC: ``tanh(mean)``) of the actor after this step's update; the action L2 penalty
acts on ``r`` alone and has no ``phi`` term. ``phi`` takes an Adam step with its own traced
learning rate ``hp.controller_lr`` whenever the actor does (once the critic gate opens; TD3: every
``policy_delay`` updates), in each parameter's share of its range
(:func:`rpl_jax.controller_params.to_unit`: ``controller_lr`` is a share of the range per
step), then is projected into the controller's ranges; while the actor is frozen ``phi`` is
left bit for bit as it was. Transitions
collected under an older ``phi`` are treated as off-policy data for the current controller
(the controller is part of the env, slowly changing at a small learning rate). Only stateless controllers are supported (the
update batch has no controller state). With ``train_controller`` off nothing here runs:
``AlgoState.controller`` is ``()`` and training is the classic path.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from envs.controller import Controller
from rpl_jax.algos.common import ADAM, Algo, AlgoState, HParams, gated_adam_step, residual_action
from rpl_jax.controller_params import bind, from_unit, initial_phi, to_unit, unit_grads


@struct.dataclass
class ControllerState:
    """``phi``: ``{name: float32 []}`` (see :mod:`rpl_jax.controller_params`); ``opt``: its
    Adam state."""

    phi: dict
    opt: Any


def init(controller: Controller) -> ControllerState:
    phi = initial_phi(controller)
    return ControllerState(phi=phi, opt=ADAM.init(phi))


def loss(phi: dict, controller: Controller, algo: Algo, state: AlgoState, x: jax.Array, obs: Any,
         hp: HParams) -> jax.Array:
    """Controller loss (module docstring). ``x``: normalised inputs ``[B, x_dim]``; ``obs``:
    the same transitions' raw observations (leaves ``[B, ...]``, HER goals included)."""
    r = jax.lax.stop_gradient(algo.act(state, x, jax.random.key(0), hp, True))
    base = jax.vmap(lambda o: bind(controller, phi)(o))(obs)
    g = residual_action(base, r, hp.residual_scale)
    r_eff = r + (g - jax.lax.stop_gradient(g)) / hp.residual_scale
    return -jnp.mean(jnp.min(algo.q(state, x, r_eff), axis=0))


def update(controller: Controller, algo: Algo, state: AlgoState, x: jax.Array, obs: Any, hp: HParams,
           on: jax.Array) -> tuple[AlgoState, dict]:
    """One projected Adam step of ``state.controller`` where ``on``; ``controller_loss`` metric."""
    cs: ControllerState = state.controller
    value, grads = jax.value_and_grad(loss)(cs.phi, controller, algo, state, x, obs, hp)
    ranges = controller.ranges
    unit, opt = gated_adam_step(on, to_unit(cs.phi, ranges), cs.opt, unit_grads(grads, ranges), hp.controller_lr)
    phi = jax.tree_util.tree_map(lambda new, old: jnp.where(on, new, old), from_unit(unit, ranges), cs.phi)
    return state.replace(controller=ControllerState(phi=phi, opt=opt)), {
        "controller_loss": value
    }


def bound_controller(controller: Controller | None, state: AlgoState) -> Controller | None:
    """The controller the policy acts with: ``phi`` from ``state`` when joint training."""
    if not isinstance(state.controller, ControllerState):
        return controller
    return bind(controller, state.controller.phi)
