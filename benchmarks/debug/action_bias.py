"""How much constant action bias a controller tolerates: its success with a per-episode bias.

    PYTHONPATH=. python benchmarks/debug/action_bias.py --env PegInHole --controller keyframes \
        [--bias 0 0.005 0.015 0.05] [--envs 32] [--seed 0]

Each episode adds ``b * s`` to every action the controller takes, ``s`` a random sign per
action dimension drawn once per episode, and clips to [-1, 1]; it prints the success at the
episode's last step and the mean return per bias ``b`` (in action units). A residual that the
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


def biased_episode(venv: VecEnv, controller, key: jax.Array, bias: jax.Array) -> tuple:
    """``(success [N], return [N])`` of one episode per env with the controller's actions biased
    by ``bias * sign`` (a random sign per env and action dimension)."""
    k_reset, k_sign, k_ctrl = jax.random.split(key, 3)
    n, a = venv.num_envs, venv.action_size
    sign = jax.random.choice(k_sign, jnp.array([-1.0, 1.0]), (n, a))
    state = venv.reset(k_reset)
    cstate = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), controller.init_state())

    def body(carry, k):
        state, cstate = carry
        keys = jax.random.split(k, n)
        action, cstate = jax.vmap(controller.step)(state.obs, cstate, keys)
        state = venv.step(state, jnp.clip(action + bias * sign, -1.0, 1.0))
        return (state, cstate), (state.metrics["is_success"], state.reward)

    steps = venv.episode_length - 1  # the last step of the episode, before its auto-reset
    _, (success, reward) = jax.lax.scan(body, (state, cstate), jax.random.split(k_ctrl, steps))
    return success[-1], jnp.sum(reward, axis=0)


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
    run = jax.jit(lambda k, b: biased_episode(venv, controller, k, b))
    for b in args.bias:
        success, ret = run(jax.random.key(args.seed), jnp.float32(b))
        print(f"bias {b:.4f}: success {float(jnp.mean(success)):.3f}  return {float(jnp.mean(ret)):.1f}", flush=True)


if __name__ == "__main__":
    main()
