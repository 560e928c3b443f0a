"""SAC: a squashed Gaussian actor, twin critics (no target actor) and a learned temperature
whose target entropy is ``-|A|`` by default.

In residual mode the squashed sample ``tanh(u)`` is the residual, so the env action is
``clip(f(s) + tanh(u), -1, 1)``; the deterministic (evaluation) residual is ``tanh(mean)``.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from rpl_jax.algos.common import (ADAM, Algo, AlgoState, Batch, HParams, adam_step, gated_adam_step, split_act,
                                  td_target)
from rpl_jax.networks import Critic, GaussianActor, tanh_gaussian_sample


def init_sac(actor: GaussianActor, critic: Critic, action_size: int):
    """``init(key, x_dim, hp)``: the actor, the critics (their copy as the target) and the
    temperature ``log(init_alpha)``, each with its Adam state."""

    def init(key: jax.Array, x_dim: int, hp: HParams) -> AlgoState:
        k_a, k_c = jax.random.split(key)
        x = jnp.zeros((1, x_dim), jnp.float32)
        pa = actor.init(k_a, x)
        pc = critic.init(k_c, x, jnp.zeros((1, action_size), jnp.float32))
        log_alpha = jnp.log(hp.init_alpha)
        return AlgoState(
            actor=pa,
            critic=pc,
            target_actor=(),
            target_critic=pc,
            actor_opt=ADAM.init(pa),
            critic_opt=ADAM.init(pc),
            log_alpha=log_alpha,
            alpha_opt=ADAM.init(log_alpha),
            step=jnp.zeros((), jnp.int32),
        )

    return init


def sample(out, key: jax.Array, hp: HParams, deterministic: bool) -> jax.Array:
    """The residual from the actor's ``(mean, log_std)``: ``tanh(mean)`` when deterministic,
    else a squashed Gaussian sample."""
    mean, log_std = out
    if deterministic:
        return jnp.tanh(mean)
    return tanh_gaussian_sample(key, mean, log_std)[0]


def critic_loss(actor: GaussianActor, critic: Critic, critic_params, state: AlgoState, batch: Batch, key: jax.Array,
                hp: HParams):
    """Both critics' squared TD error against the soft target (the min of the target critics
    at a sampled next action, less ``alpha * log pi``); returns ``(loss, q [2, B])``."""
    next_a, next_logp = tanh_gaussian_sample(key, *actor.apply(state.actor, batch.next_x))
    next_q = jnp.min(critic.apply(state.target_critic, batch.next_x, next_a), axis=0)
    alpha = jnp.exp(state.log_alpha)
    target = jax.lax.stop_gradient(td_target(batch, next_q - alpha * next_logp, hp))
    q = critic.apply(critic_params, batch.x, batch.action)
    return jnp.mean(jnp.square(q - target[None])), q


def actor_loss(actor: GaussianActor, critic: Critic, actor_params, critic_params, log_alpha, batch: Batch,
               key: jax.Array, hp: HParams):
    """``alpha * log pi - min Q`` at a sampled action, plus ``action_l2`` on the residual;
    returns ``(loss, log pi [B])``."""
    a, logp = tanh_gaussian_sample(key, *actor.apply(actor_params, batch.x))
    q = jnp.min(critic.apply(critic_params, batch.x, a), axis=0)
    loss = jnp.mean(jnp.exp(log_alpha) * logp - q) + hp.action_l2 * jnp.mean(jnp.square(a))
    return loss, logp


def alpha_loss(log_alpha, logp, hp: HParams):
    """The temperature's loss: minimising it raises ``log_alpha`` while the policy's entropy
    (``-log pi``) is below ``target_entropy``, and lowers it while above."""
    return -jnp.mean(log_alpha * jax.lax.stop_gradient(logp + hp.target_entropy))


def update(actor: GaussianActor, critic: Critic, learn_alpha: bool, state: AlgoState, batch: Batch, key: jax.Array,
           hp: HParams, actor_on: jax.Array):
    """One gradient step of the critics, then of the actor and (with ``learn_alpha``) the
    temperature where ``actor_on``; returns ``(state, metrics)``."""
    k_c, k_a = jax.random.split(key)
    (c_loss, q), c_grads = jax.value_and_grad(functools.partial(critic_loss, actor, critic), has_aux=True)(
        state.critic, state, batch, k_c, hp)
    critic_params, critic_opt = adam_step(state.critic, state.critic_opt, c_grads, hp.critic_lr)
    (a_loss, logp), a_grads = jax.value_and_grad(functools.partial(actor_loss, actor, critic), has_aux=True)(
        state.actor, critic_params, state.log_alpha, batch, k_a, hp
    )
    actor_params, actor_opt = gated_adam_step(actor_on, state.actor, state.actor_opt, a_grads, hp.actor_lr)
    log_alpha, alpha_opt = state.log_alpha, state.alpha_opt
    if learn_alpha:
        al_grad = jax.grad(alpha_loss)(state.log_alpha, logp, hp)
        log_alpha, alpha_opt = gated_adam_step(actor_on, log_alpha, alpha_opt, al_grad, hp.alpha_lr)
    state = state.replace(
        actor=actor_params,
        critic=critic_params,
        actor_opt=actor_opt,
        critic_opt=critic_opt,
        log_alpha=log_alpha,
        alpha_opt=alpha_opt,
        step=state.step + 1,
    )
    metrics = {"critic_loss": c_loss, "actor_loss": a_loss, "q_mean": jnp.mean(q), "alpha": jnp.exp(log_alpha)}
    return state, metrics


def make_sac(
    hidden, action_size: int, zero_last: bool, learn_alpha: bool, log_std_min: float, log_std_max: float,
    init_log_std: float = 0.0,
) -> Algo:
    """SAC as an :class:`Algo`: :func:`init_sac`, :func:`sample`, :func:`update` over one
    :class:`GaussianActor` and two critics."""
    actor = GaussianActor(hidden, action_size, zero_last, log_std_min, log_std_max, init_log_std)
    critic = Critic(hidden, num_critics=2)
    act, act_rows = split_act(lambda state, x: actor.apply(state.actor, x), sample)
    return Algo(name="sac", init=init_sac(actor, critic, action_size), act=act, act_rows=act_rows,
                update=functools.partial(update, actor, critic, learn_alpha),
                q=lambda state, x, a: critic.apply(state.critic, x, a))
