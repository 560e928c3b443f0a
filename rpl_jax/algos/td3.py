"""TD3: DDPG's actor and exploration, plus clipped double Q, target policy smoothing and
delayed actor updates (every ``policy_delay`` gradient steps, gated with ``lax.cond``)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from rpl_jax.algos.common import Algo, AlgoState, Batch, HParams, adam_step, gated_adam_step, td_target
from rpl_jax.algos.ddpg import actor_loss_fn, deterministic_act, init_deterministic
from rpl_jax.networks import Critic, DeterministicActor


def make_td3(hidden, action_size: int, zero_last: bool, policy_delay: int) -> Algo:
    actor = DeterministicActor(hidden, action_size, zero_last)
    critic = Critic(hidden, num_critics=2)
    actor_loss = actor_loss_fn(actor, critic)

    def critic_loss(critic_params, state: AlgoState, batch: Batch, key: jax.Array, hp: HParams):
        next_a = actor.apply(state.target_actor, batch.next_x)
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
        on = actor_on & (state.step % policy_delay == 0)
        actor_params, actor_opt = gated_adam_step(on, state.actor, state.actor_opt, a_grads, hp.actor_lr)
        state = state.replace(
            actor=actor_params, critic=critic_params, actor_opt=actor_opt, critic_opt=critic_opt, step=state.step + 1
        )
        return state, {"critic_loss": c_loss, "actor_loss": a_loss, "q_mean": jnp.mean(q)}

    return Algo(
        name="td3",
        init=init_deterministic(actor, critic, action_size),
        act=deterministic_act(actor),
        update=update,
        q=lambda state, x, a: critic.apply(state.critic, x, a),
    )
