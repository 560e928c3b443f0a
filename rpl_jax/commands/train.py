"""``rpl-jax train | sweep | eval | plot``: training runs and what is done with them.

- ``train CONFIG [--set k=v ...] [--seeds N] [--out DIR] [--resume DIR] [--devices N|all]
  [--distributed]``: one jitted, seed-vmapped call per epoch; the run directory is described
  in :mod:`rpl_jax.runner`. ``--resume DIR`` continues from DIR's last committed checkpoint
  (CONFIG defaults to DIR/config.yaml) and fails, naming them, on config differences, and
  naming the file on a damaged checkpoint, ``config.yaml`` or ``metrics.csv``;
  ``--resume-from-older`` falls back past a damaged newest checkpoint to the next-older intact one.
  ``--devices`` sets ``train.devices`` (:mod:`rpl_jax.sharding`); ``--distributed`` joins a
  multi-host run first (``jax.distributed.initialize``); only process 0 writes the run
  directory's logs, config and policies (all processes write the checkpoints).
- ``sweep SWEEP.yaml``: a grid over coefficients and seeds (:mod:`rpl_jax.sweep`).
- ``eval RUN_DIR [--episodes N]``: the exported deterministic policies, without the
  training state.
- ``plot RUN_DIR ...``: success (or any metric) vs env steps (``--x wall_s``: wall-clock; both
  side by side: ``--x env_steps wall_s``), median and standard error over seeds, PNG and SVG.

Configs are validated before anything is compiled: every error at once, exit status 2.
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import os
import sys
import time
from envs.validation import check_seeds
from rpl_jax import config as config_lib
from rpl_jax.commands.args import add_estimate_args, positive_int_arg
from rpl_jax.device_memory import check_replay_fits
from rpl_jax.export import export_policies
from rpl_jax.loading import load_checked
from rpl_jax.paths import check_new_dir, check_out_file
from rpl_jax.runner import epoch_line

def add_train_parser(subparsers) -> argparse.ArgumentParser:
    """Adds ``train``, ``sweep``, ``eval`` and ``plot`` to an ``argparse`` sub-parser group."""
    p = subparsers.add_parser("train", help="train DDPG / TD3 / SAC (+HER, residual) from a YAML config")
    p.add_argument("config", nargs="?", default=None,
                   help="YAML experiment file, e.g. configs/fetch_reach/ddpg.yaml (with --resume: DIR/config.yaml)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="dotted override, e.g. --set algo.actor_lr=3e-4 (repeatable)")
    p.add_argument("--seeds", type=positive_int_arg, default=None, help="independent runs vmapped in one call (default 1)")
    p.add_argument("--out", default=None, help="run directory (default runs/<config name>-<time>)")
    p.add_argument("--resume", default=None, metavar="DIR", help="continue the run in DIR from its last checkpoint")
    p.add_argument("--resume-from-older", action="store_true",
                   help="with --resume: if the newest checkpoint is damaged, resume from the next-older intact one "
                        "(the damaged one is moved to DIR/damaged_checkpoints/)")
    p.add_argument("--devices", default=None, metavar="N|all",
                   help="data-parallel over N devices or all of them (sets train.devices; default 1)")
    d = p.add_argument_group("several hosts (one process per host; see the README)")
    d.add_argument("--distributed", action="store_true",
                   help="call jax.distributed.initialize first (arguments detected on Slurm / Open MPI, or given below)")
    d.add_argument("--coordinator", default=None, metavar="HOST:PORT", help="process 0's address")
    d.add_argument("--num-processes", type=positive_int_arg, default=None, help="processes (hosts) in the run")
    d.add_argument("--process-id", type=int, default=None, help="this process's index, 0 .. num-processes - 1")
    p.set_defaults(func=run_train)

    s = subparsers.add_parser("sweep", help="grid over traced coefficients and seeds, one vmapped call per group")
    s.add_argument("sweep_file", help="sweep YAML (base config, grid, seeds); see rpl_jax/sweep.py")
    s.add_argument("--out", default=None, help="sweep directory (default runs/<sweep name>-<time>)")
    s.set_defaults(func=run_sweep)

    e = subparsers.add_parser("eval", help="evaluate a run's exported deterministic policies")
    e.add_argument("run_dir", help="run directory (or one policy directory)")
    add_estimate_args(e)  # the same defaults as rollout's: the same policy gets the same figure
    e.set_defaults(func=run_eval)

    q = subparsers.add_parser("plot", help="success vs env steps (median, standard error over seeds), PNG + SVG")
    q.add_argument("run_dirs", nargs="+", help="run directories (one curve each)")
    q.add_argument("--metric", default="eval_success", help="metrics.csv column (default eval_success)")
    q.add_argument("--x", nargs="+", default=["env_steps"], choices=("env_steps", "wall_s"), dest="x_axes",
                   help="x axis, or several side by side (default env_steps; wall_s: the run's wall-clock)")
    q.add_argument("--out", default=None, help="output path without suffix (default FIRST_RUN/plots/METRIC)")
    q.set_defaults(func=run_plot)
    return p


def run_sweep(args) -> int:
    """``rpl-jax sweep``: :func:`rpl_jax.sweep.run_sweep` into a new ``--out``."""
    from rpl_jax import sweep

    if args.out:
        check_new_dir(args.out)
    return sweep.run_sweep(args.sweep_file, args.out)


def _check_before_joining(args) -> None:
    """What a multi-host run can check before ``jax.distributed.initialize`` (which waits up
    to minutes for every process and must come before any JAX backend): the config, both of
    its ``accelerator:`` variants, without the task (building it starts JAX), and that the
    coordinator's host resolves."""
    path = args.config or (os.path.join(args.resume, "config.yaml") if args.resume else None)
    if path is not None and os.path.isfile(path):
        config_lib.load(path, list(args.overrides), check_env=False, backend="cpu",  # no backend started
                        saved=bool(args.resume and not args.config))
    if args.coordinator:
        import socket

        host, _, port = args.coordinator.rpartition(":")
        if not host or not port.isdigit():
            raise ValueError(f"--coordinator {args.coordinator}: expected HOST:PORT")
        try:
            socket.getaddrinfo(host.strip("[]"), int(port))
        except OSError as e:
            raise ValueError(f"--coordinator {args.coordinator}: cannot resolve {host} ({e})") from None


def _load_run_config(path: str, overrides, saved: dict):
    """:func:`load_checked` of a run directory's ``config.yaml`` on resume: every error names
    the file, and so does a config that differs from the one its newest checkpoint saved (an
    edited or damaged file), before anything is built."""
    from rpl_jax import checkpoint

    try:
        cfg, env, ctrl = load_checked(path, overrides, saved=True)
    except ValueError as e:
        text = str(e)
        raise ValueError(text if path in text else f"{path}: {text}") from None
    try:
        differences = checkpoint.config_differences(saved["config"], config_lib.load(path, check_env=False,
                                                                                     backend="cpu", saved=True))
    except (ValueError, KeyError, TypeError):  # a checkpoint of another version: the restore says why
        differences = []
    if differences:
        shown = differences[:6] + ([f"... and {len(differences) - 6} more"] if len(differences) > 6 else [])
        raise ValueError(f"{path} differs from the config saved in checkpoint {saved['epoch']} (was it edited or "
                         f"damaged?):\n  " + "\n  ".join(shown) + "\nrestore the file, or give the config to resume "
                         "with as CONFIG")
    return cfg, env, ctrl


def _join_if_distributed(args) -> None:
    """``--distributed``: the checks that can come first, then ``jax.distributed.initialize``
    (before anything initialises a JAX backend); the host flags without it are an error."""
    given = [f for f, v in (("--coordinator", getattr(args, "coordinator", None)),
                            ("--num-processes", getattr(args, "num_processes", None)),
                            ("--process-id", getattr(args, "process_id", None))) if v is not None]
    if given and not getattr(args, "distributed", False):
        raise ValueError(f"{', '.join(given)} only apply to a multi-host run: add --distributed")
    if getattr(args, "distributed", False):  # before anything initialises a JAX backend
        _check_before_joining(args)
        import jax

        try:
            jax.distributed.initialize(args.coordinator, args.num_processes, args.process_id)
        except (ValueError, RuntimeError) as e:
            raise ValueError(f"--distributed: {e}; outside Slurm / Open MPI give --coordinator HOST:PORT "
                             "--num-processes N --process-id I") from None


def _resumed_meta(args) -> dict | None:
    """With ``--resume DIR``: the metadata of DIR's checkpoint to resume from, after checking
    that no process trains there and that ``--out`` (if given) names DIR; else None."""
    older = bool(getattr(args, "resume_from_older", False))
    if older and not args.resume:
        raise ValueError("--resume-from-older applies to a resumed run: add --resume DIR")
    if not args.resume:
        return None
    if not os.path.isdir(args.resume):
        raise ValueError(f"--resume {args.resume}: no such run directory")
    from rpl_jax.checkpoint import NoCheckpoint, latest_meta
    from rpl_jax.runner import busy_error, lock_holder

    holder = lock_holder(args.resume)  # a live run before its first checkpoint has none either
    if holder is not None:
        raise busy_error(args.resume, holder)

    try:  # before the config is read: a run stopped before its first checkpoint has none
        saved = latest_meta(args.resume, older=older)
    except NoCheckpoint as e:
        raise ValueError(f"--resume {args.resume}: {e}; nothing to resume (a run stopped before its first "
                         "checkpoint?): train again with --out in a new or empty directory") from None
    if args.out and os.path.abspath(args.out) != os.path.abspath(args.resume):
        raise ValueError("--out and --resume name different directories; --resume continues in place")
    return saved


def _load_config(args, saved: dict | None):
    """``(path, cfg, env, controller)`` of CONFIG (or a resumed run's ``config.yaml``) with
    ``--set`` and ``--devices`` applied."""
    path = args.config or (os.path.join(args.resume, "config.yaml") if args.resume else None)
    if path is None:
        raise ValueError("a CONFIG file is required (or --resume DIR)")
    devices = getattr(args, "devices", None)
    overrides = list(args.overrides) + ([f"train.devices={devices}"] if devices else [])
    if args.resume and not args.config:
        return (path, *_load_run_config(path, overrides, saved))
    return (path, *load_checked(path, overrides))


def _check_new_run_dir(run_dir: str) -> None:
    """A new run's directory must be free: no process training there, nothing a run wrote
    (the error says whether ``--resume`` would continue it)."""
    from rpl_jax import runner
    from rpl_jax.checkpoint import DIRNAME, NoCheckpoint, latest_meta

    hint = ""
    holder = runner.lock_holder(run_dir) if os.path.isdir(run_dir) else None
    if holder is not None:
        raise runner.busy_error(run_dir, holder)
    if os.path.isdir(os.path.join(run_dir, DIRNAME)):
        try:
            latest_meta(run_dir)
            hint = f" (continue its training with --resume {run_dir})"
        except NoCheckpoint:
            hint = " (it holds no committed checkpoint: a run stopped before its first; remove it to start again)"
        except ValueError as e:
            hint = f" ({e})"
    check_new_dir(run_dir, hint=hint)


def run_train(args) -> int:
    """Runs the ``train`` command; config errors raise one ``ValueError`` before compiling."""
    _join_if_distributed(args)
    run_dir = args.resume or args.out
    saved = _resumed_meta(args)
    path, cfg, env, ctrl = _load_config(args, saved)
    if run_dir is None:
        stem = os.path.splitext(os.path.basename(path))[0]
        run_dir = os.path.join("runs", f"{stem}-{time.strftime('%Y%m%d-%H%M%S')}")
    import jax

    from rpl_jax import runner

    if saved is not None and args.seeds is None:
        seeds = saved["seeds"]
    else:
        check_seeds(cfg.train.seed, args.seeds or 1)
        seeds = [cfg.train.seed + i for i in range(args.seeds or 1)]
    if saved is not None:
        done = saved["epoch"]  # every checkpoint's meta has it
        if cfg.train.epochs < done:
            raise ValueError(f"train.epochs={cfg.train.epochs}: {run_dir} has already trained {done} epochs; give "
                             f"--set train.epochs={done} or more (a larger value continues the run)")
    elif jax.process_index() == 0:
        _check_new_run_dir(run_dir)
    with runner.claim_run_dir(run_dir) if jax.process_index() == 0 else contextlib.nullcontext():
        with runner.library_log(run_dir) if jax.process_index() == 0 else contextlib.nullcontext():
            return _train(args, cfg, env, ctrl, run_dir, seeds)


def _initial_state(args, cfg, env, trainer, ckpt, seeds: list[int], run_dir: str):
    """``(ts, start)``: the state restored from the run's checkpoint with ``--resume`` (saying
    so, and naming any damaged checkpoint passed over), else a new one at epoch 0."""
    import jax
    import numpy as np

    if not args.resume:
        check_replay_fits(trainer.buffer_nbytes * len(seeds), trainer.setup.placement.devices)
        return trainer.init(seeds), 0
    template = jax.eval_shape(lambda: trainer.init(seeds))
    hp = jax.tree_util.tree_map(lambda x: np.broadcast_to(x, (len(seeds),) + x.shape),
                                config_lib.hparams(cfg, env.action_size))
    ts, start = ckpt.restore(template, hp=hp, older=bool(getattr(args, "resume_from_older", False)))
    ts = trainer.place(ts)
    for epoch, reason, moved in ckpt.fell_back:
        print(f"checkpoint {epoch} is damaged ({reason}): moved to {moved}; resuming from checkpoint {start} "
              "(--resume-from-older)", file=sys.stderr, flush=True)
    print(f"resumed {run_dir} at epoch {start}")
    return ts, start


def _run_loop(args, cfg, trainer, ckpt, ts, start: int, seeds: list[int], run_dir: str, primary: bool):
    """The epochs from ``start`` on (:func:`rpl_jax.runner.run_epochs`), process 0 writing the
    logs, the config and the best policies; returns ``(ts, epochs_done, interrupted)``."""
    from rpl_jax import runner

    n_seeds = len(seeds)
    placement = trainer.setup.placement
    steps = trainer.setup.steps_per_epoch
    # A resumed run's metrics.csv is checked first: a damaged one is refused before anything is written.
    log = runner.RunLog(run_dir, seeds, resume_epoch=start, steps_per_epoch=steps) if primary else None
    if primary:
        runner.write_config(run_dir, cfg)
    per_seed = trainer.buffer_nbytes
    print(f"replay buffer: {trainer.setup.buffer.capacity} episodes x T={trainer.setup.buffer.episode_length}, "
          f"{per_seed / 2**20:.1f} MiB per seed, {n_seeds * per_seed / 2**20:.1f} MiB for {n_seeds} seed(s)")
    print(f"devices: {placement.describe()}; run dir: {run_dir}")
    from rpl_jax.best_policy import BestPolicies

    best = BestPolicies(run_dir, cfg, seeds, resume=bool(args.resume)) if primary and cfg.train.keep_best else None
    if primary and start < cfg.train.epochs:
        print(f"epoch {start:4d}: compiling (or loading from the compilation cache), then running; the ETA "
              "starts after it", flush=True)
    try:
        return runner.run_epochs(
            trainer.epoch, ts, start=start, epochs=cfg.train.epochs,
            logs=[(log, slice(0, n_seeds))] if log else [],
            steps_per_epoch=steps, progress=runner.Progress(cfg.train.epochs),
            checkpoint=ckpt.save if ckpt and cfg.train.checkpoint_every else None,
            every=cfg.train.checkpoint_every, line=epoch_line(steps, trainer.setup.updates_per_epoch) if primary else None,
            after_epoch=best,
        )
    finally:
        if log:
            log.close()


def _finish(cfg, ts, seeds: list[int], run_dir: str, start: int, done: int, interrupted: bool, primary: bool) -> int:
    """Exports the policies and prints the per-seed table (process 0; a stopped run's too, and
    a finished run's again on resume), then the exit status."""
    from rpl_jax import runner

    if primary and (done > start or not interrupted):  # a stopped run's too; a finished run re-exports on resume
        export_policies(run_dir, cfg, ts, seeds, done)
        print(f"policy exported to {os.path.join(run_dir, 'policy')} (after epoch {done - 1})", flush=True)
        from rpl_jax.run_summary import seed_table, summary_line

        print("\n".join(seed_table(run_dir)), flush=True)
        summary = summary_line(run_dir) if cfg.algo.residual else None
        if summary:
            print(summary, flush=True)
    if interrupted:
        print(f"stopped after epoch {done - 1}; continue with: rpl-jax train --resume {run_dir}", flush=True)
        return runner.INTERRUPTED
    return 0


def _train(args, cfg, env, ctrl, run_dir: str, seeds: list[int]) -> int:
    """``run_train`` after its checks, with the run directory claimed: build and place the
    state, run the epochs, export the policies."""
    import jax

    from rpl_jax.checkpoint import Checkpointer
    from rpl_jax.train import make_train

    trainer = make_train(cfg, env, ctrl)
    primary = jax.process_index() == 0
    ckpt = (Checkpointer(run_dir, cfg, seeds, replay_shards=trainer.setup.placement.shards)
            if (cfg.train.checkpoint_every or args.resume) else None)
    try:
        ts, start = _initial_state(args, cfg, env, trainer, ckpt, seeds, run_dir)
        ts, done, interrupted = _run_loop(args, cfg, trainer, ckpt, ts, start, seeds, run_dir, primary)
    finally:
        if ckpt is not None:
            ckpt.close()
    return _finish(cfg, ts, seeds, run_dir, start, done, interrupted, primary)


def keep_aside(path: str) -> str | None:
    """Renames an existing file ``NAME.EXT`` to the first free ``NAME-k.EXT`` (k = 1, 2, ...)
    so that writing ``path`` anew loses nothing; returns the new path, or None if there was none."""
    if not os.path.lexists(path):
        return None
    stem, ext = os.path.splitext(path)
    aside = next(p for k in itertools.count(1) if not os.path.lexists(p := f"{stem}-{k}{ext}"))
    os.rename(path, aside)
    return aside


def run_eval(args) -> int:
    """Evaluates every exported policy of a run; prints and writes ``eval.json``."""
    from rpl_jax.export import find_policies, read_meta

    paths = find_policies(args.run_dir)
    out = os.path.join(args.run_dir, "eval.json")
    check_out_file(out, "eval", replace=True)  # before evaluating; an earlier one is kept aside (below)
    import jax
    import numpy as np

    from envs.env import VecEnv
    from rpl_jax.export import config_key, load_policy_apply
    from rpl_jax.rollout import evaluate_episodes, make_episode_fn, progress_printer

    results = []
    compiled: dict = {}  # one episode program per config and batch size, shared by the seeds
    loaded = [(path, read_meta(path), *load_policy_apply(path)) for path in paths]  # every file read before compiling
    for path, meta, env, apply, params, cstate0 in loaded:
        n = min(args.num_envs, args.episodes)
        venv = VecEnv(env, n)
        key = (config_key(path, params), n)
        fresh = key not in compiled
        if fresh:
            compiled[key] = make_episode_fn(venv, apply, cstate0, takes_params=True)
        summary = evaluate_episodes(venv, None, cstate0, args.episodes, jax.random.key(args.seed),
                                    episode_fn=compiled[key], params=params,
                                    progress=progress_printer(f"eval {os.path.basename(path)}", compiles=fresh))
        summary.update(policy=path, seed=meta["seed"], env=meta["env"], controller=meta["controller"])
        results.append(summary)
        print(f"{path}: success {summary['success_rate']:.3f}  return {summary['return']:.4g}  "
              f"({args.episodes} episodes)")
    rates = [r["success_rate"] for r in results]
    print(f"success over {len(rates)} polic{'y' if len(rates) == 1 else 'ies'}: median {np.median(rates):.3f}, "
          f"mean {np.mean(rates):.3f}")
    kept = keep_aside(out)
    if kept:
        print(f"kept the earlier {out} as {kept}")
    with open(out, "w") as f:
        json.dump({"episodes": args.episodes, "seed": args.seed, "policies": results}, f, indent=1)
    print(f"wrote {out}")
    return 0


def run_plot(args) -> int:
    """Plots ``--metric`` of each run directory's ``metrics.csv`` (PNG and SVG)."""
    for d in args.run_dirs:
        if not os.path.isfile(os.path.join(d, "metrics.csv")):
            raise ValueError(f"{d}: no metrics.csv (not a run directory)")
    from rpl_jax import plots

    labels = {label: os.path.join(d, "metrics.csv") for label, d in zip(plots.run_labels(args.run_dirs), args.run_dirs)}
    panels = {plots.X_LABELS[x]: plots.curves_from_csvs(labels, args.metric, x) for x in dict.fromkeys(args.x_axes)}
    out = args.out or os.path.join(args.run_dirs[0], "plots", args.metric)
    for suffix in (".png", ".svg"):  # the default, under the run's plots/, is remade each time
        check_out_file(out + suffix, replace=args.out is None)
    success = args.metric.endswith("success")
    paths = plots.plot_panels(panels, out, ylabel="success rate" if success else args.metric,
                              ylim=plots.SUCCESS_YLIM if success else None)
    for p in paths:
        print(f"wrote {p}")
    return 0
