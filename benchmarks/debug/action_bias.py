"""How much constant action bias a controller tolerates: its success with a per-episode bias.

    PYTHONPATH=. python benchmarks/debug/action_bias.py --env PegInHole --controller keyframes \
        [--bias 0 0.005 0.015 0.05] [--envs 32] [--seed 0]

Each episode adds ``b * s`` to every action the controller takes, ``s`` a random sign per
action dimension drawn once per episode, and clips to [-1, 1]; it prints the success at the
episode's final step and the mean return per bias ``b`` (in action units), from the episode
engine the evaluations use (:func:`rpl_jax.rollout.make_episode_fn`). A residual that the
critic pushes one way for a whole episode acts like such a bias, so the bias at which success
falls is the scale of residual the controller can take without help (benchmarks/NOTES.md,
"The TD target clipped to the task's value range").
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp

import envs
from envs.env import VecEnv
from rpl_jax.rollout import make_episode_fn


def biased_controller(controller):
    """A per-env policy ``(bias, obs, state, key) -> (action, state)`` for
    :func:`rpl_jax.rollout.make_episode_fn`: the controller's action plus ``bias * sign``, the
    sign drawn at the episode's first step and kept in the policy's state."""

    def policy(bias, obs, state, key):
        cstate, sign, started = state
        k_sign, k_ctrl = jax.random.split(key)
        sign = jnp.where(started, sign, jax.random.choice(k_sign, jnp.array([-1.0, 1.0]), sign.shape))
        action, cstate = controller.step(obs, cstate, k_ctrl)
        return jnp.clip(action + bias * sign, -1.0, 1.0), (cstate, sign, jnp.ones_like(started))

    return policy


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", required=True)
    p.add_argument("--controller", required=True)
    p.add_argument("--bias", type=float, nargs="+", default=[0.0, 0.005, 0.015, 0.05])
    p.add_argument("--envs", type=int, default=32)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    env = envs.make(args.env)
    venv = VecEnv(env, args.envs)
    controller = envs.make_controller(args.env, args.controller)
    state0 = (controller.init_state(), jnp.zeros(env.action_size), jnp.zeros((), bool))
    run = make_episode_fn(venv, biased_controller(controller), state0, takes_params=True)
    for b in args.bias:
        stats = run(jax.random.key(args.seed), jnp.float32(b))
        print(f"bias {b:.4f}: success {float(jnp.mean(stats['success'])):.3f}  "
              f"return {float(jnp.mean(stats['return'])):.1f}", flush=True)


if __name__ == "__main__":
    main()
