"""Exported policies: one seed's trained policy written to a directory, found there, and loaded
back as a :class:`~rpl_jax.policy.ResidualPolicy`, without the training state.

A policy directory (``rpl-jax train`` writes ``RUN_DIR/policy/seed_<s>/``) holds ``policy.yaml``
(format, env, controller, seed, the last epoch trained counted from 0, the resolved config) and
``params.npz`` (the actor parameters, the normaliser statistics and, with joint training, the
learned controller parameters ``controller/<name>``, named by pytree path).
"""

from __future__ import annotations

import glob
import math
import os
import shutil
import warnings
import zipfile
from typing import Any, Callable

import numpy as np

from rpl_jax import config as config_lib
from rpl_jax.config import Config

POLICY_FILE = "policy.yaml"
PARAMS_FILE = "params.npz"
FORMAT = 1


def save_policy(path: str, cfg: Config, actor: Any, norm: Any, *, controller: dict | None = None,
                seed: int | None = None, epoch: int | None = None, eval_success: float | None = None) -> str:
    """Writes one seed's policy (``actor`` params, ``norm`` statistics and, with joint
    training, the learned controller parameters ``controller`` = ``phi``; no leading seed
    axis) to the directory ``path``; returns ``path``.

    The files are written to a hidden sibling directory that then takes ``path``'s place, so
    a process killed while exporting (a SIGKILL after the SIGTERM grace) leaves either the
    previous policy or the new one, never a ``params.npz`` of one epoch beside the
    ``policy.yaml`` of another (a kill between the two renames leaves the previous one in
    ``.NAME.old-PID``, which the next export of ``path`` puts back or clears)."""
    from rpl_jax.checkpoint import leaves_by_path

    path = os.path.normpath(path)
    parent, name = os.path.split(path)
    os.makedirs(parent or ".", exist_ok=True)
    _recover(path)
    tmp = os.path.join(parent, f".{name}.tmp-{os.getpid()}")
    os.makedirs(tmp)
    tree = {"actor": actor, "norm": norm}
    if controller is not None:
        tree["controller"] = controller
    arrays = {"/".join(k): np.asarray(v) for k, v in leaves_by_path(tree).items()}
    np.savez(os.path.join(tmp, PARAMS_FILE), **arrays)
    meta = {"format": FORMAT, "env": cfg.env.name, "controller": cfg.env.controller, "seed": seed, "epoch": epoch,
            "params_sha256": file_sha256(os.path.join(tmp, PARAMS_FILE)), "config": config_lib.to_nested(cfg)}
    if eval_success is not None:  # the training evaluation that chose it (rpl_jax.best_policy)
        meta["eval_success"] = float(eval_success)
    with open(os.path.join(tmp, POLICY_FILE), "w") as f:
        f.write(config_lib.safe_dump(meta, sort_keys=False))
    if os.path.exists(path):  # a directory cannot replace a non-empty one: move it aside first
        os.rename(path, os.path.join(parent, f".{name}.old-{os.getpid()}"))
    os.rename(tmp, path)
    _recover(path)  # other files of the old directory (an eval.json) move into the new one
    return path


def file_sha256(path: str) -> str:
    """The sha256 of a file's bytes (an export records its ``params.npz``'s; loading checks it)."""
    import hashlib

    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _recover(path: str) -> None:
    """Finishes or undoes an export of ``path`` that was killed: a half-written hidden
    ``.NAME.tmp-*`` is deleted; an old directory moved aside (``.NAME.old-*``) is put back if
    ``path`` is missing, otherwise its files other than the policy's own join ``path``."""
    parent, name = os.path.split(path)
    for stale in glob.glob(os.path.join(parent, f".{name}.tmp-*")):
        shutil.rmtree(stale, ignore_errors=True)
    for old in glob.glob(os.path.join(parent, f".{name}.old-*")):
        if not os.path.exists(path):
            os.rename(old, path)
            continue
        for entry in os.listdir(old):
            if entry not in (POLICY_FILE, PARAMS_FILE) and not os.path.exists(os.path.join(path, entry)):
                os.rename(os.path.join(old, entry), os.path.join(path, entry))
        shutil.rmtree(old, ignore_errors=True)


def find_policies(path: str) -> list[str]:
    """The policy directories at ``path``: itself, its ``seed_*`` (a run's ``policy`` folder,
    or a copy of one), or a run directory's ``policy/seed_*``; seeds in numeric order."""
    if not os.path.exists(path):
        raise ValueError(f"{path}: no such file or directory")
    if os.path.isfile(os.path.join(path, POLICY_FILE)):
        return [path]

    def seed_of(p):  # numeric seeds in order, then any other seed_* name (e.g. a renamed copy)
        tail = os.path.basename(os.path.dirname(p))[len("seed_"):]
        return (0, int(tail), "") if tail.lstrip("-").isdigit() else (1, 0, tail)

    found = (sorted(glob.glob(os.path.join(path, "seed_*", POLICY_FILE)), key=seed_of)
             or sorted(glob.glob(os.path.join(path, "policy", "seed_*", POLICY_FILE)), key=seed_of))
    if not found:
        raise ValueError(f"{path}: no exported policy (neither {POLICY_FILE}, seed_*/{POLICY_FILE} nor "
                         f"policy/seed_*/{POLICY_FILE})")
    return [os.path.dirname(p) for p in found]


def pick_policy(path: str) -> tuple[str, str | None]:
    """The one policy directory a command that acts with one policy uses for ``path``, and a
    line saying which and why when ``path`` holds several (None when it holds one): the seed
    whose last epoch's kept evaluation was best in the run's ``metrics.csv`` (ties: the lowest
    seed), or the first seed where there is no log to choose by."""
    found = find_policies(path)
    if len(found) == 1:
        return found[0], None
    names = [os.path.basename(p) for p in found]
    run_dir = path if os.path.isdir(os.path.join(path, "policy")) else os.path.dirname(os.path.abspath(path))
    hint = f"name one with {os.path.join(os.path.dirname(found[0]), 'seed_N')}"
    try:
        from rpl_jax.run_summary import run_seeds

        final = {f"seed_{s}": v["final_kept_success"] for s, v in run_seeds(run_dir).items()}
    except (OSError, KeyError, ValueError):
        final = {}
    scored = [(final[n], -i) for i, n in enumerate(names) if final.get(n) is not None and not math.isnan(final[n])]
    if not scored:
        return found[0], f"{path} holds {len(found)} policies; using {names[0]} (no metrics.csv to choose by); {hint}"
    score, neg = max(scored)
    return found[-neg], (f"{path} holds {len(found)} policies; using {names[-neg]}, the best last evaluation "
                         f"({score:.3f}) of the run's metrics.csv; {hint}")


# What every exported policy.yaml holds (save_policy); "epoch" and "eval_success" are extras.
META_KEYS = ("env", "controller", "seed", "config")
# Resolved-config keys every export since the first has written (a moved key at its old place,
# rpl_jax.config.MOVED), and loading needs: a file cut short (its tail is the train section) lacks some.
REQUIRED_CONFIG = ("env.name", "env.controller", "algo.name", "algo.hidden", "algo.depth", "algo.residual",
                   "train.num_envs", "train.eval.envs")


def read_meta(path: str) -> dict:
    file = os.path.join(path, POLICY_FILE)
    meta = config_lib.read_yaml(file)
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        found = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise ValueError(f"{path}: not a policy of format {FORMAT} ({file} has format {found!r})")
    missing = [k for k in META_KEYS if k not in meta]
    if not missing and isinstance(meta["config"], dict):
        cfg = config_lib.with_moved_keys(meta["config"])
        missing = [f"config.{key}" for key in REQUIRED_CONFIG if not config_lib.holds(cfg, key)]
    elif not missing:
        missing = ["config (a mapping)"]
    if missing:
        raise ValueError(f"{file}: lacks {', '.join(missing)} (cut short, edited, or not written by rpl-jax's "
                         "export); export it again (rpl-jax train --resume RUN re-exports a finished run)")
    return meta


def load_policy(path: str, **env_overrides: Any) -> tuple[Any, Callable, Any]:
    """Rebuilds an exported policy as one env's function (:func:`load_residual_policy`).

    Returns ``(env, policy_fn, cstate0)``, ``policy_fn(obs, cstate, key) -> (action, cstate)``
    the deterministic :meth:`~rpl_jax.policy.ResidualPolicy.act`.
    """
    env, policy = load_residual_policy(path, **env_overrides)
    return env, policy.act, policy.init_cstate()


def config_key(path: str, params: Any = None, **env_overrides: Any) -> str:
    """What decides an exported policy's compiled program: its resolved config (the seed aside,
    which only picks the parameters), the ``env_overrides`` it is loaded with, and the structure
    and shapes of its ``params`` (e.g. whether learned controller parameters are present).
    Policies with equal keys can share one ``make_episode_fn(..., takes_params=True)``."""
    import json

    import jax

    meta = read_meta(path)
    shapes = None if params is None else repr(jax.tree_util.tree_map(np.shape, params))
    return json.dumps({**meta["config"], "train": {**meta["config"]["train"], "seed": None},
                       "_env_overrides": repr(sorted(env_overrides.items())), "_params": shapes}, sort_keys=True)


def load_policy_apply(path: str, **env_overrides: Any) -> tuple[Any, Callable, Any, Any]:
    """Rebuilds an exported policy with its parameters as an argument.

    Args:
      path: a policy directory (see :func:`save_policy`).
      env_overrides: task options applied over the training config's (e.g. another friction
        range, to test robustness).

    Returns:
      ``(env, apply, params, cstate0)`` with ``apply(params, obs, cstate, key) -> (action,
      cstate)`` for ONE env (:data:`rpl_jax.rollout.PolicyFn` with the parameters first): the
      deterministic :meth:`~rpl_jax.policy.ResidualPolicy.act` with ``params`` in place of its
      own; ``params`` this policy's (:attr:`~rpl_jax.policy.ResidualPolicy.params`: actor,
      normaliser and any learned controller parameters) and ``cstate0`` the controller's
      initial state. ``apply`` does not depend on ``params``' values, so one compile serves
      every seed of a run.
    """
    env, policy = load_residual_policy(path, **env_overrides)

    def apply(params, obs, cstate, key):
        return policy.with_params(params).act(obs, cstate, key)

    return env, apply, policy.params, policy.init_cstate()


def load_residual_policy(path: str, **env_overrides: Any) -> tuple[Any, Any]:
    """``(env, policy)``: the task of an exported policy (``env_overrides`` over its training
    config's options) and the :class:`~rpl_jax.policy.ResidualPolicy` it exported. Builds the
    env, the controller, the actor and the normaliser, nothing of training (no replay, nothing
    compiled).

    The controller acts with the config's parameters (its defaults, overridden by
    ``env.controller_params``), or with the learned ones where ``params.npz`` has them. An
    export of a joint-training run written before these were saved lacks them: it loads with
    the config's (the values training started from), with a warning."""
    import envs
    from rpl_jax.checkpoint import from_host
    from rpl_jax.controller_params import initial_phi
    from rpl_jax.policy import initial_policy

    meta = read_meta(path)
    try:
        raw = config_lib.upgrade_resolved(meta["config"])
    except ValueError as e:  # a removed switch it acted with
        raise ValueError(f"{path}: {e}") from None
    cfg = config_lib.from_dict(raw)
    env, ctrl = envs.make_with_controller(cfg.env.name, cfg.env.controller, **{**cfg.env.overrides, **env_overrides})
    policy = initial_policy(cfg, env, ctrl)  # shapes only
    nested = read_params(path, meta)
    template = {"actor": policy.actor, "norm": policy.norm}
    if "controller" in nested:
        template["controller"] = initial_phi(policy.controller)
    elif cfg.algo.train_controller:
        warnings.warn(f"{path}: no learned controller parameters saved (an older export); the controller acts "
                      "with the config's, the values training started from", stacklevel=2)
    return env, policy.with_params(from_host(nested, template))


def read_params(path: str, meta: dict) -> dict:
    """``params.npz`` of the policy directory ``path`` as nested ``{name: array}`` (names split
    at ``/``), its bytes checked against the sha256 its ``policy.yaml`` (``meta``) records."""
    params_file = os.path.join(path, PARAMS_FILE)
    recorded = meta.get("params_sha256")  # exports from before checksums have none
    if recorded is not None and os.path.isfile(params_file) and file_sha256(params_file) != recorded:
        raise ValueError(f"{params_file}: its bytes differ from the sha256 its {POLICY_FILE} records (damaged or "
                         "edited); export it again (rpl-jax train --resume RUN re-exports a finished run)")
    nested: dict = {}
    try:
        with np.load(params_file) as f:
            for name in f.files:
                node = nested
                *parents, leaf = name.split("/")
                for p in parents:
                    node = node.setdefault(p, {})
                node[leaf] = f[name]
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise ValueError(f"{params_file}: not a readable policy file ({type(e).__name__}); "
                         "export it again (rpl-jax train --resume RUN re-exports a finished run)") from None
    return nested


def export_policies(run_dir: str, cfg, ts, seeds, done: int, part: slice | None = None, *,
                    folder: str = "policy", scores: dict | None = None) -> None:
    """Writes ``run_dir/<folder>/seed_<s>/`` for each seed (``part`` of the run axis), after
    ``done`` epochs: its ``policy.yaml`` records ``epoch: done - 1``, the last epoch trained,
    counted from 0 as ``metrics.csv`` and the epoch lines count. With ``scores``
    (``{j: eval_success}``, j indexing ``seeds``) only those seeds, with their score."""
    import jax

    part = part or slice(0, len(seeds))
    from rpl_jax.sharding import fetch

    phi = ts.algo.controller.phi if cfg.algo.train_controller else None  # learned controller parameters
    actor, norm, phi = fetch((ts.algo.actor, ts.norm, phi))
    for j, (i, seed) in enumerate(zip(range(part.start, part.stop), seeds)):
        if scores is not None and j not in scores:
            continue
        actor_i, norm_i, phi_i = jax.tree_util.tree_map(lambda x: x[i], (actor, norm, phi))
        save_policy(os.path.join(run_dir, folder, f"seed_{seed}"), cfg, actor_i, norm_i, controller=phi_i,
                    seed=seed, epoch=done - 1, eval_success=None if scores is None else scores[j])
