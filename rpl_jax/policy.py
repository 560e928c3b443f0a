"""The residual policy as one value: the env acts ``clip(f(s) + scale * r(x), -1, 1)``.

:class:`ResidualPolicy` holds everything that acts: the controller ``f`` (None from scratch)
and any learned parameters of it, the actor's action function and parameters, the normaliser
statistics that make its input ``x`` and the traced coefficients (``residual_scale`` among
them). It is a pytree: its arrays are leaves, so one compiled program serves every policy of
the same shapes.
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp
from flax import struct

from envs.controller import Controller
from rpl_jax import config as config_lib
from rpl_jax.algos import AlgoState, HParams, make_algo
from rpl_jax.algos.common import residual_action
from rpl_jax.controller_params import bind, with_params
from rpl_jax.normalizer import RunningStats, init_stats, normalize


@struct.dataclass
class ResidualPolicy:
    """A residual policy (module docstring).

    Attributes:
      controller: the base controller for one env, or None (from scratch: the actor acts).
      act_fn: the learner's ``Algo.act``, ``(AlgoState, x [B, x_dim], key, hp, deterministic)
        -> residual [B, A]`` in [-1, 1]; it reads the actor parameters alone.
      actor: the actor network's parameters.
      norm: normaliser statistics, ``{"observation", "goal"}`` (goal tasks) or ``{"obs"}``.
      hp: traced coefficients: ``residual_scale``, the input clips ``obs_clip`` and
        ``norm_clip``, and the exploration's, for an exploring residual.
      norm_eps: the normaliser's smallest standard deviation.
      phi: learned controller parameters (joint training), or None: the controller's own.
    """

    controller: Controller | None = struct.field(pytree_node=False)
    act_fn: Callable = struct.field(pytree_node=False)
    actor: Any
    norm: dict
    hp: HParams
    norm_eps: float = struct.field(pytree_node=False)
    phi: Any = None

    @property
    def scale(self) -> jax.Array:
        """``algo.residual_scale``: the env acts ``clip(f + scale * r)``."""
        return self.hp.residual_scale

    @property
    def params(self) -> dict:
        """What an export stores: ``{"actor", "norm"}`` and, when learned, ``"controller"``."""
        learned = {} if self.phi is None else {"controller": self.phi}
        return {"actor": self.actor, **learned, "norm": self.norm}

    def with_params(self, params: dict) -> "ResidualPolicy":
        """This policy with the parameters of :attr:`params`' layout (e.g. another seed's)."""
        return self.replace(actor=params["actor"], norm=params["norm"], phi=params.get("controller"))

    def acting_controller(self) -> Controller | None:
        """The controller as it acts: with :attr:`phi` where it was learned."""
        if self.controller is None or self.phi is None:
            return self.controller
        return bind(self.controller, self.phi)

    def init_cstate(self) -> Any:
        """One env's controller state at an episode's start (``()`` when stateless or none)."""
        return self.controller.init_state() if self.controller is not None else ()

    def inputs(self, obs: Any) -> jax.Array:
        """The actor's input ``[B, x_dim]`` of a batch of raw observations: clipped, normalised
        ``[observation, desired_goal]`` (or the flat observation)."""
        return observation_input(self.norm, self.hp, self.norm_eps, obs)

    def residual(self, obs: Any, key: jax.Array, deterministic: bool | jax.Array = True) -> jax.Array:
        """The actor's residual ``[B, A]`` on a batch of raw observations (exploring unless
        ``deterministic``; a Python bool or a traced one)."""
        return self.act_fn(actor_state(self.actor), self.inputs(obs), key, self.hp, deterministic)

    def act(self, obs: Any, cstate: Any, key: jax.Array, deterministic: bool | jax.Array = True) -> tuple:
        """One env's action ``[A]`` and its next controller state: the controller acts on the
        raw observation with ``key``, the actor adds its residual (the same ``key``; a
        deterministic residual ignores it) and the sum is clipped to [-1, 1]."""
        batched = jax.tree_util.tree_map(lambda x: x[None], obs)
        controller = self.acting_controller()
        if controller is None:
            return residual_action(None, self.residual(batched, key, deterministic)[0]), cstate
        base, cstate = controller.step(obs, cstate, key)
        residual = self.residual(batched, key, deterministic)[0]
        return residual_action(base, residual, self.scale), cstate


    def act_envs(self, obs: Any, cstate: Any, key: jax.Array, deterministic: bool | jax.Array = True) -> tuple:
        """A batch of N envs' actions ``[N, A]``, the residuals ``[N, A]`` (what the replay
        buffer stores: the controller is part of the env, Silver et al.'s view) and the next
        controller states: :meth:`act` over N envs, the key split once into the actor's and the
        controllers' (one per env). The actor's last layer is zero-initialised, so a fresh
        policy's deterministic residual is exactly 0 (SAC: ``tanh(mean)``) and it acts as the
        controller, bit for bit; from scratch the residual is the action."""
        k_res, k_ctrl = jax.random.split(key)
        controller = self.acting_controller()
        if controller is None:
            residual = self.residual(obs, k_res, deterministic)
            return residual_action(None, residual), residual, cstate
        keys = jax.random.split(k_ctrl, jax.tree_util.tree_leaves(obs)[0].shape[0])
        base, cstate = jax.vmap(lambda o, c, k: controller.step(o, c, k))(obs, cstate, keys)
        residual = self.residual(obs, k_res, deterministic)
        return residual_action(base, residual, self.scale), residual, cstate


def actor_state(actor: Any) -> AlgoState:
    """An :class:`AlgoState` holding ``actor`` alone: what ``Algo.act`` reads."""
    return AlgoState(actor=actor, critic=(), target_actor=(), target_critic=(), actor_opt=(), critic_opt=(),
                     log_alpha=(), alpha_opt=(), step=jnp.zeros((), jnp.int32))


def observation_input(norm: dict, hp: HParams, eps: float, obs: Any) -> jax.Array:
    """The observation part of :meth:`ResidualPolicy.inputs`: each part clipped to
    ``obs_clip``, normalised by its statistics and clipped to ``norm_clip``."""

    def norm_one(stats: RunningStats, x):
        return normalize(stats, jnp.clip(x, -hp.obs_clip, hp.obs_clip), hp.norm_clip, eps)

    if "goal" in norm:
        return jnp.concatenate(
            [norm_one(norm["observation"], obs["observation"]), norm_one(norm["goal"], obs["desired_goal"])], axis=-1
        )
    return norm_one(norm["obs"], obs)


def initial_norm(obs_shapes: Any, goal: bool) -> dict:
    """Empty normaliser statistics for observations of ``obs_shapes`` (a task's reset ``obs``)."""
    if goal:
        return {"observation": init_stats(obs_shapes["observation"].shape[-1]),
                "goal": init_stats(obs_shapes["desired_goal"].shape[-1])}
    return {"obs": init_stats(obs_shapes.shape[-1])}


def input_size(obs_shapes: Any, goal: bool) -> int:
    """``x_dim``, the width of the actor's input (:meth:`ResidualPolicy.inputs`)."""
    if goal:
        return int(obs_shapes["observation"].shape[-1] + obs_shapes["desired_goal"].shape[-1])
    return int(obs_shapes.shape[-1])


def initial_policy(cfg: config_lib.Config, env: Any, controller: Controller | None,
                   key: jax.Array | None = None) -> ResidualPolicy:
    """The policy ``cfg`` trains on ``env`` before training: the controller with the config's
    ``env.controller_params``, the learner's actor initialised with ``key`` (with None, its
    shapes alone: ``jax.ShapeDtypeStruct`` leaves, a template to load parameters into), empty
    normaliser statistics and the config's coefficients. Nothing is compiled."""
    if controller is not None and cfg.env.controller_params:
        controller = with_params(controller, cfg.env.controller_params)
    algo = make_algo(cfg.algo, env.action_size, config_lib.init_log_std(cfg.algo))
    hp = config_lib.hparams(cfg, env.action_size)
    goal = bool(env.goal_conditioned)
    obs_shapes = jax.eval_shape(env.reset, jax.random.key(0)).obs
    x_dim = input_size(obs_shapes, goal)
    init = lambda k: algo.init(k, x_dim, hp).actor  # noqa: E731
    actor = jax.eval_shape(init, jax.random.key(0)) if key is None else init(key)
    return ResidualPolicy(controller=controller, act_fn=algo.act, actor=actor, norm=initial_norm(obs_shapes, goal),
                          hp=hp, norm_eps=cfg.algo.norm_eps)
