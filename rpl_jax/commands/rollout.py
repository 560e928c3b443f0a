"""``rpl-jax rollout``: a baseline controller, random actions or a trained policy on a task,
scored over episodes."""

from __future__ import annotations

import json

from rpl_jax.commands.acting import acting
from rpl_jax.commands.args import add_estimate_args, override_arg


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
    env, env_name, label, policy, pstate = acting(args)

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
