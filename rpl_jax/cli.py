"""``rpl-jax`` command line: ``rollout`` (controllers and policies), ``train`` and friends.

Arguments are validated before anything is compiled; a bad value exits with status 2 and
one line naming it and what is allowed.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys

from rpl_jax.validation import add_estimate_args, check_seeds, positive_int_arg


def _override(text: str) -> tuple:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    key, value = text.split("=", 1)
    from rpl_jax.config import yaml_value

    try:
        return key.strip(), yaml_value(value, f"--set {key.strip()}")
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _add_rollout(sub) -> None:
    p = sub.add_parser("rollout", help="run a baseline controller, random actions or a trained policy; report success")
    p.add_argument("--env", default=None, help="task name (see `rpl-jax envs`); required unless --policy")
    p.add_argument("--controller", default=None, help="baseline controller of the task; 'random' for random actions")
    p.add_argument("--policy", default=None, metavar="DIR",
                   help="a trained run (its seed with the best last evaluation) or one policy directory "
                        "(RUN_DIR/policy/seed_<s>): "
                        "its env, controller and residual")
    add_estimate_args(p)
    p.add_argument("--set", dest="overrides", type=_override, action="append", default=[],
                   metavar="KEY=VALUE", help="task option override, e.g. --set friction_range=[0.5,1.0]")
    p.add_argument("--params", default=None, metavar="YAML",
                   help="controller parameter overrides: a file written by `rpl-jax tune --out` or an inline "
                        "mapping such as '{push_gain: 0.3}'")
    p.add_argument("--json", action="store_true", help="print one JSON object as the last line")
    p.set_defaults(func=_run_rollout)


def params_arg(text: str) -> dict:
    """``--params``: a YAML file's mapping, or an inline YAML mapping."""
    import os

    from rpl_jax.config import read_yaml, yaml_value

    if os.path.isfile(text):
        values = read_yaml(text)
    elif text.endswith((".yaml", ".yml")) or os.path.isdir(text):
        raise ValueError(f"--params {text}: no such file (a YAML file written by `rpl-jax tune --out`, or an inline "
                         "mapping such as '{push_gain: 0.3}')")
    else:
        values = yaml_value(text, "--params")
    if not isinstance(values, dict):
        raise ValueError(f"--params: expected a mapping of parameter names to numbers (or a YAML file of one), got {text!r}")
    return values


def _run_rollout(args) -> int:
    import envs

    overrides = dict(args.overrides)
    if args.policy is not None:
        from rpl_jax.export import load_policy, pick_policy, read_meta

        if args.controller is not None or args.params is not None:
            raise ValueError("--policy brings its own controller: drop --controller and --params")
        path, why = pick_policy(args.policy)
        if why:
            print(why, file=sys.stderr)
        meta = read_meta(path)
        if args.env is not None and args.env != meta["env"]:
            raise ValueError(f"--env {args.env} differs from the policy's env {meta['env']}")
        env_name, label = meta["env"], f"policy {path}"
        env, policy, pstate = load_policy(path, **overrides)
    else:
        if args.env is None:
            raise ValueError("--env is required (or --policy DIR)")
        envs.check_name(args.env)
        if args.controller in (None, "random"):
            if args.params is not None:
                raise ValueError("--params sets a controller's parameters: give --controller too")
            env, ctrl = envs.make(args.env, **overrides), None
        else:
            env, ctrl = envs.make_with_controller(args.env, args.controller, **overrides)
            if args.params is not None:
                from rpl_jax.controller_params import with_params

                ctrl = with_params(ctrl, params_arg(args.params))
        env_name, label = args.env, args.controller or "random"

    import jax

    from rpl_jax.env import VecEnv
    from rpl_jax.rollout import controller_policy, evaluate_episodes, progress_printer, random_policy

    venv = VecEnv(env, args.num_envs)
    if args.policy is None:
        policy, pstate = controller_policy(ctrl) if ctrl else random_policy(env.action_size)
    summary = evaluate_episodes(venv, policy, pstate, args.episodes, jax.random.PRNGKey(args.seed),
                                progress=progress_printer("rollout"))
    summary.update(env=env_name, controller=label, seed=args.seed, device=str(jax.devices()[0].platform))
    if args.json:
        print(json.dumps(summary))
    else:
        width = max(len(k) for k in summary)
        for k, v in summary.items():
            print(f"{k:<{width}}  {v:.4g}" if isinstance(v, float) else f"{k:<{width}}  {v}")
    return 0


def _add_export(sub) -> None:
    from rpl_jax.deploy import FORMATS

    p = sub.add_parser("export", help="write a trained policy as one ONNX model or jax.export file, with a JSON "
                                      "sidecar of its inputs and outputs (docs/deploy.md)")
    p.add_argument("policy", metavar="RUN_OR_POLICY",
                   help="a trained run (its seed with the best last evaluation) or one policy directory")
    p.add_argument("--format", required=True, choices=FORMATS,
                   help="onnx (jax2onnx; pip install 'rpl_jax[onnx]') or jax (a serialized jax.export artifact)")
    p.add_argument("--out", required=True, metavar="PATH", help="the file to write; the sidecar is PATH.json")
    p.add_argument("--check", type=positive_int_arg, default=1000, metavar="N",
                   help="observations the written file is compared on against the JAX policy (default 1000)")
    p.set_defaults(func=_run_export)


def _run_export(args) -> int:
    from rpl_jax import deploy

    return deploy.run_export(args.policy, args.format, args.out, args.check)


def _add_envs(sub) -> None:
    p = sub.add_parser("envs", help="list the registered tasks and their controllers")
    p.set_defaults(func=_run_envs)


def _run_envs(args) -> int:
    import envs

    for name in envs.names():
        print(f"{name}: controllers {', '.join(envs.controller_names(name)) or '-'}")
    return 0


class OneLineParser(argparse.ArgumentParser):
    """An argument mistake is one line on stderr naming the command (and where help is), exit 2,
    as every other mistake is; not argparse's usage block."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from rpl_jax import __version__

    parser = OneLineParser(prog="rpl-jax", description="Residual policy learning on MuJoCo MJX: roll out controllers "
                           "and policies, train, sweep, evaluate, plot, render, tune controllers and export policies.")
    parser.add_argument("--version", action="version", version=f"rpl-jax {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_rollout(sub)
    _add_envs(sub)
    _add_export(sub)
    if importlib.util.find_spec("rpl_jax.train_cli") is not None:
        from rpl_jax import train_cli

        train_cli.add_train_parser(sub)
    if importlib.util.find_spec("rpl_jax.render_cli") is not None:
        from rpl_jax import render_cli

        render_cli.add_render_parser(sub)
    if importlib.util.find_spec("rpl_jax.tune_cli") is not None:
        from rpl_jax import tune_cli

        tune_cli.add_tune_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from rpl_jax import xla_cache

    xla_cache.enable()
    try:
        if isinstance(getattr(args, "seed", None), int):  # rollout, eval, render, tune (train checks its own)
            check_seeds(args.seed, 1, "--seed")
        return int(args.func(args) or 0)
    except (ValueError, OSError) as e:  # OSError: a file the command could not read or write, named by it
        print(f"rpl-jax {args.command}: error: {e}", file=sys.stderr)
        return 2
    except (RuntimeError, MemoryError) as e:  # jax.errors.JaxRuntimeError: XLA could not allocate
        if not is_out_of_memory(e):
            raise
        print(f"rpl-jax {args.command}: error: {out_of_memory(args.command, e)}", file=sys.stderr)
        return 1


# What sets the device memory a command needs, for the one-line out-of-memory error.
MEMORY_KNOBS = {
    "train": "train.num_envs, train.buffer_size, algo.batch_size or --seeds",
    "sweep": "train.num_envs, train.buffer_size, algo.batch_size, the seeds or the grid points of a group",
}


# How XLA says it could not allocate: RESOURCE_EXHAUSTED on an accelerator; on the CPU an
# INTERNAL error "... Out of memory allocating N bytes".
OUT_OF_MEMORY = ("RESOURCE_EXHAUSTED", "Out of memory", "out of memory")


def is_out_of_memory(error: BaseException) -> bool:
    """Whether ``error`` is an allocation failure (XLA's, on any backend, or the host's)."""
    return isinstance(error, MemoryError) or any(m in str(error) for m in OUT_OF_MEMORY)


def out_of_memory(command: str, error: Exception) -> str:
    """One line for an XLA RESOURCE_EXHAUSTED error: what ran out and which sizes to lower
    (what a run had already written, checkpoints and exports, is kept)."""
    first = (str(error).strip().splitlines() or [type(error).__name__])[0][:300]
    knobs = MEMORY_KNOBS.get(command, "--num-envs (or --episodes)")
    return f"out of memory ({first}); lower {knobs}"


if __name__ == "__main__":
    sys.exit(main())
