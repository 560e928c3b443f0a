"""What acts in ``rpl-jax rollout`` and ``rpl-jax render``: a trained policy (``--policy``), a
task's controller (``--env`` with ``--controller``) or random actions (``--env`` alone)."""

from __future__ import annotations

import sys
from typing import Any, Callable, NamedTuple

import envs
from rpl_jax.commands.args import params_arg


class Acting(NamedTuple):
    env: Any
    env_name: str
    label: str
    """``"policy DIR"``, the controller's name or ``"random"``."""
    policy: Callable
    """A per-env :data:`rpl_jax.rollout.PolicyFn`."""
    pstate: Any
    """The policy's initial state (a stateful controller's)."""


def acting(args) -> Acting:
    """The task and what acts in it from the command's ``--env``, ``--controller``, ``--policy``,
    ``--set`` and ``--params`` (when the command has it); bad combinations raise one
    ``ValueError`` before anything is built."""
    overrides = dict(args.overrides)
    params = getattr(args, "params", None)
    if args.policy is not None:
        from rpl_jax.export import load_residual_policy, pick_policy, read_meta

        if args.controller is not None or params is not None:
            raise ValueError("--policy brings its own controller and parameters: drop --controller and --params")
        path, why = pick_policy(args.policy)
        if why:
            print(why, file=sys.stderr)
        env_name = read_meta(path)["env"]
        if args.env not in (None, env_name):
            raise ValueError(f"--env {args.env} differs from the policy's task {env_name} ({path})")
        env, policy = load_residual_policy(path, **overrides)
        return Acting(env, env_name, f"policy {path}", policy.act, policy.init_cstate())
    from rpl_jax.rollout import controller_policy, random_policy

    if args.env is None:
        raise ValueError("give --env NAME (with a --controller, or random actions) or --policy RUN_DIR")
    envs.check_name(args.env)
    if args.controller in (None, "random"):
        if params is not None:
            raise ValueError("--params sets a controller's parameters: give --controller too")
        env = envs.make(args.env, **overrides)
        return Acting(env, args.env, "random", *random_policy(env.action_size))
    env, ctrl = envs.make_with_controller(args.env, args.controller, **overrides)
    if params is not None:
        from rpl_jax.controller_params import with_params

        ctrl = with_params(ctrl, params_arg(params))
    return Acting(env, args.env, args.controller, *controller_policy(ctrl))
