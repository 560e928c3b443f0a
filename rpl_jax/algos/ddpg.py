"""DDPG (HER baselines flavour): deterministic tanh actor, one critic, target networks."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from rpl_jax.algos.common import (
    ADAM,
    Algo,
    AlgoState,
    Batch,
    HParams,
    actor_gate,
    adam_step,
    explore,
    gated_adam_step,
    split_act,
    td_target,
)
from rpl_jax.networks import Critic, DeterministicActor


def init_deterministic(actor: DeterministicActor, critic: Critic, action_size: int):
    """``init(key, x_dim, hp)`` for learners with a deterministic actor and target actor."""

    def init(key: jax.Array, x_dim: int, hp: HParams) -> AlgoState:
        del hp
        k_a, k_c = jax.random.split(key)
        x = jnp.zeros((1, x_dim), jnp.float32)
        a = jnp.zeros((1, action_size), jnp.float32)
        pa = actor.init(k_a, x)
        pc = critic.init(k_c, x, a)
        return AlgoState(
            actor=pa,
            critic=pc,
            target_actor=pa,
            target_critic=pc,
            actor_opt=ADAM.init(pa),
            critic_opt=ADAM.init(pc),
            log_alpha=(),
            alpha_opt=(),
            step=jnp.zeros((), jnp.int32),
        )

    return init


def deterministic_act(actor: DeterministicActor) -> tuple:
    """``(act, act_rows)`` (:func:`split_act`): the actor's tanh output, plus the A.1
    exploration (:func:`explore`) when not deterministic."""

    def forward(state: AlgoState, x: jax.Array) -> jax.Array:
        return actor.apply(state.actor, x)

    def sample(action: jax.Array, key: jax.Array, hp: HParams, deterministic: bool) -> jax.Array:
        return action if deterministic else explore(key, action, hp)

    return split_act(forward, sample)


def actor_loss_fn(actor: DeterministicActor, critic: Critic):
    """``-Q_1(s, pi(s)) + action_l2 * mean(pi(s)^2)`` (the penalty acts on the tanh output,
    i.e. the residual in residual mode, as in HER baselines)."""

    def loss(actor_params, critic_params, batch: Batch, hp: HParams):
        pi = actor.apply(actor_params, batch.x)
        q = critic.apply(critic_params, batch.x, pi)[0]
        return -jnp.mean(q) + hp.action_l2 * jnp.mean(jnp.square(pi))

    return loss


def make_deterministic(name: str, hidden, action_size: int, zero_last: bool, num_critics: int,
                       smoothing: bool, policy_delay: int) -> Algo:
    """The DDPG family: a deterministic tanh actor, ``num_critics`` critics whose minimum forms
    the target, optional target policy smoothing, and actor updates every ``policy_delay``
    critic updates (gated by a select). DDPG is (1, False, 1), TD3 (2, True, delay)."""
    actor = DeterministicActor(hidden, action_size, zero_last)
    critic = Critic(hidden, num_critics=num_critics)
    actor_loss = actor_loss_fn(actor, critic)

    def critic_loss(critic_params, state: AlgoState, batch: Batch, key: jax.Array, hp: HParams):
        next_a = actor.apply(state.target_actor, batch.next_x)
        if smoothing:
            noise = jnp.clip(hp.policy_noise * jax.random.normal(key, next_a.shape), -hp.noise_clip, hp.noise_clip)
            next_a = jnp.clip(next_a + noise, -1.0, 1.0)
        next_q = jnp.min(critic.apply(state.target_critic, batch.next_x, next_a), axis=0)
        target = jax.lax.stop_gradient(td_target(batch, next_q, hp))
        q = critic.apply(critic_params, batch.x, batch.action)
        return jnp.mean(jnp.square(q - target[None])), q

    def update(state: AlgoState, batch: Batch, key: jax.Array, hp: HParams, actor_on: jax.Array):
        (c_loss, q), c_grads = jax.value_and_grad(critic_loss, has_aux=True)(state.critic, state, batch, key, hp)
        critic_params, critic_opt = adam_step(state.critic, state.critic_opt, c_grads, hp.critic_lr)
        a_loss, a_grads = jax.value_and_grad(actor_loss)(state.actor, critic_params, batch, hp)
        on = actor_gate(actor_on, state.step, policy_delay)
        actor_params, actor_opt = gated_adam_step(on, state.actor, state.actor_opt, a_grads, hp.actor_lr)
        state = state.replace(
            actor=actor_params, critic=critic_params, actor_opt=actor_opt, critic_opt=critic_opt, step=state.step + 1
        )
        return state, {"critic_loss": c_loss, "actor_loss": a_loss, "q_mean": jnp.mean(q)}

    act, act_rows = deterministic_act(actor)
    return Algo(
        name=name,
        init=init_deterministic(actor, critic, action_size),
        act=act,
        act_rows=act_rows,
        update=update,
        q=lambda state, x, a: critic.apply(state.critic, x, a),
        policy_delay=policy_delay,
    )


def make_ddpg(hidden, action_size: int, zero_last: bool) -> Algo:
    """DDPG (HER baselines flavour): one critic, no smoothing, the actor updated every step."""
    return make_deterministic("ddpg", hidden, action_size, zero_last, 1, False, 1)
