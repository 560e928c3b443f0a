"""``rpl-jax`` command line: ``rollout`` (controllers and policies), ``train`` and friends.

Arguments are validated before anything is compiled; a bad value exits with status 2 and
one line naming it and what is allowed.
"""

from __future__ import annotations

import argparse
import sys

import envs
from envs.validation import check_seeds
from rpl_jax.commands import render, rollout, train, tune
from rpl_jax.commands.args import positive_int_arg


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
    rollout.add_rollout_parser(sub)
    _add_envs(sub)
    _add_export(sub)
    train.add_train_parser(sub)
    render.add_render_parser(sub)
    tune.add_tune_parser(sub)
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
