"""``rpl-jax rollout``: a baseline controller, random actions or a trained policy on a task,
scored over episodes."""

from __future__ import annotations

import json
import sys

import envs
from rpl_jax.commands.args import add_estimate_args, override_arg, params_arg


def add_rollout_parser(sub) -> None:
    p = sub.add_parser("rollout", help="run a baseline controller, random actions or a trained policy; report success")
    p.add_argument("--env", default=None, help="task name (see `rpl-jax envs`); required unless --policy")
    p.add_argument("--controller", default=None, help="baseline controller of the task; 'random' for random actions")
    p.add_argument("--policy", default=None, metavar="DIR",
                   help="a trained run (its seed with the best last evaluation) or one policy directory "
                        "(RUN_DIR/policy/seed_<s>): "
                        "its env, controller and residual")
    add_estimate_args(p)
    p.add_argument("--set", dest="overrides", type=override_arg, action="append", default=[],
                   metavar="KEY=VALUE", help="task option override, e.g. --set friction_range=[0.5,1.0]")
    p.add_argument("--params", default=None, metavar="YAML",
                   help="controller parameter overrides: a file written by `rpl-jax tune --out` or an inline "
                        "mapping such as '{push_gain: 0.3}'")
    p.add_argument("--json", action="store_true", help="print one JSON object as the last line")
    p.set_defaults(func=run_rollout)


def run_rollout(args) -> int:
    env, env_name, label, policy, pstate = _acting(args)

    import jax

    from envs.env import VecEnv
    from rpl_jax.rollout import evaluate_episodes, progress_printer

    summary = evaluate_episodes(VecEnv(env, args.num_envs), policy, pstate, args.episodes,
                                jax.random.PRNGKey(args.seed), progress=progress_printer("rollout"))
    summary.update(env=env_name, controller=label, seed=args.seed, device=str(jax.devices()[0].platform))
    if args.json:
        print(json.dumps(summary))
    else:
        width = max(len(k) for k in summary)
        for k, v in summary.items():
            print(f"{k:<{width}}  {v:.4g}" if isinstance(v, float) else f"{k:<{width}}  {v}")
    return 0


def _acting(args) -> tuple:
    """``(env, env_name, label, policy, pstate0)``: the task and what acts in it, a trained
    policy (``--policy``: its :class:`~rpl_jax.policy.ResidualPolicy`), a controller or random
    actions, as a per-env :data:`rpl_jax.rollout.PolicyFn` and its initial state."""
    overrides = dict(args.overrides)
    if args.policy is not None:
        from rpl_jax.export import load_residual_policy, pick_policy, read_meta

        if args.controller is not None or args.params is not None:
            raise ValueError("--policy brings its own controller: drop --controller and --params")
        path, why = pick_policy(args.policy)
        if why:
            print(why, file=sys.stderr)
        meta = read_meta(path)
        if args.env is not None and args.env != meta["env"]:
            raise ValueError(f"--env {args.env} differs from the policy's env {meta['env']}")
        env, policy = load_residual_policy(path, **overrides)
        return env, meta["env"], f"policy {path}", policy.act, policy.init_cstate()
    from rpl_jax.rollout import controller_policy, random_policy

    if args.env is None:
        raise ValueError("--env is required (or --policy DIR)")
    envs.check_name(args.env)
    if args.controller in (None, "random"):
        if args.params is not None:
            raise ValueError("--params sets a controller's parameters: give --controller too")
        env = envs.make(args.env, **overrides)
        return (env, args.env, "random", *random_policy(env.action_size))
    env, ctrl = envs.make_with_controller(args.env, args.controller, **overrides)
    if args.params is not None:
        from rpl_jax.controller_params import with_params

        ctrl = with_params(ctrl, params_arg(args.params))
    return (env, args.env, args.controller, *controller_policy(ctrl))
