"""Actor and critic MLPs (Flax linen).

Linen rather than nnx: a linen module is a stateless description whose ``init`` / ``apply``
are pure functions of an explicit parameter pytree, which is what ``jax.vmap`` over seeds,
polyak averaging, buffer donation and checkpointing want; nnx's mutable objects would have
to be split into graph/state at every one of those boundaries.

``zero_last`` zero-initialises the final layer (kernel and bias) so a residual actor starts
at exactly 0 (tanh(0) = 0): the residual policy then *is* the controller.
"""

from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp


class MLP(nn.Module):
    """ReLU MLP ``[..., in] -> [..., out]``; linear output."""

    hidden: Sequence[int]
    out: int
    zero_last: bool = False

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for width in self.hidden:
            x = nn.relu(nn.Dense(width)(x))
        if self.zero_last:
            return nn.Dense(self.out, kernel_init=nn.initializers.zeros, bias_init=nn.initializers.zeros)(x)
        return nn.Dense(self.out)(x)


class DeterministicActor(nn.Module):
    """``x [B, x_dim] -> tanh(MLP(x)) [B, action_size]`` (DDPG, TD3)."""

    hidden: Sequence[int]
    action_size: int
    zero_last: bool = False

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        return jnp.tanh(MLP(self.hidden, self.action_size, self.zero_last)(x))


class GaussianActor(nn.Module):
    """``x [B, x_dim] -> (mean, log_std)``, each ``[B, action_size]``, pre-tanh (SAC).

    ``log_std`` is the network's output plus ``init_log_std`` (so a zero-initialised last layer
    starts at std ``exp(init_log_std)``), clipped to ``[log_std_min, log_std_max]`` (Residual
    Policy Learning report, appendix A.2: [-20, 2]).
    """

    hidden: Sequence[int]
    action_size: int
    zero_last: bool = False
    log_std_min: float = -20.0
    log_std_max: float = 2.0
    init_log_std: float = 0.0

    @nn.compact
    def __call__(self, x: jax.Array) -> tuple[jax.Array, jax.Array]:
        out = MLP(self.hidden, 2 * self.action_size, self.zero_last)(x)
        mean, log_std = jnp.split(out, 2, axis=-1)
        if self.init_log_std:  # 0 adds nothing, so the default program is unchanged
            log_std = log_std + self.init_log_std
        return mean, jnp.clip(log_std, self.log_std_min, self.log_std_max)


class Critic(nn.Module):
    """``num_critics`` independent Q-networks: ``(x [B, x_dim], a [B, A]) -> [num_critics, B]``."""

    hidden: Sequence[int]
    num_critics: int = 1

    @nn.compact
    def __call__(self, x: jax.Array, action: jax.Array) -> jax.Array:
        ensemble = nn.vmap(
            MLP,
            variable_axes={"params": 0},
            split_rngs={"params": True},
            in_axes=None,
            out_axes=0,
            axis_size=self.num_critics,
        )
        return ensemble(self.hidden, 1)(jnp.concatenate([x, action], axis=-1))[..., 0]


def tanh_gaussian_sample(key: jax.Array, mean: jax.Array, log_std: jax.Array):
    """Reparameterised ``a = tanh(u)``, ``u ~ N(mean, std)``: ``(a [B, A], log_prob [B])``."""
    u = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    gauss = -0.5 * jnp.square((u - mean) / jnp.exp(log_std)) - log_std - 0.5 * jnp.log(2.0 * jnp.pi)
    # log(1 - tanh(u)^2) written stably.
    log_det = 2.0 * (jnp.log(2.0) - u - jax.nn.softplus(-2.0 * u))
    return jnp.tanh(u), jnp.sum(gauss - log_det, axis=-1)
