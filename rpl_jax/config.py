"""Experiment configuration: frozen dataclasses, YAML loading, dotted overrides, validation.

Defaults are the Residual Policy Learning report's appendix A.1 (DDPG + HER). Every error of
a config (unknown keys with a did-you-mean, wrong types, impossible values) is collected and
raised at once, in one ``ValueError``, before anything is traced or compiled.

Scaling to thousands of envs: one cycle collects ``num_envs * T`` transitions (A.1 with 2
envs: 100 per cycle for 50 updates of 256, a replay ratio of ~128 sampled per new
transition). With 4096 envs a cycle brings 204,800 new transitions, so keep the ratio sane by
raising ``algo.batch_size`` (e.g. 4096-16384; larger batches are nearly free on an
accelerator) and ``train.updates_per_cycle`` together, and lower ``cycles_per_epoch``;
``buffer_size`` must then hold many cycles (>= 20 x num_envs x T). ``her_k``, ``gamma`` and
the learning rates need not change; polyak is per target update (see ``target_update``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import math
import os
import re
import types
import typing
from typing import TYPE_CHECKING, Any, Callable, Iterable

import yaml

from envs.validation import did_you_mean, shown

if TYPE_CHECKING:  # jax is imported lazily: validating a config must not wait for it
    from rpl_jax.algos.common import HParams


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    name: str = "FetchReach"
    """Registered task name (``envs.names()``)."""
    controller: str | None = None
    """Baseline controller name (``envs.controller_names(name)``); required iff residual."""
    overrides: dict = dataclasses.field(default_factory=dict)
    """Task config overrides passed to ``envs.make``, e.g. ``{reward_type: dense}``."""
    controller_params: dict = dataclasses.field(default_factory=dict)
    """Overrides of the controller's tunable parameters, e.g. ``{push_gain: 0.8}``; names
    and ranges are the controller's ``ranges`` (checked before compilation)."""


@dataclasses.dataclass(frozen=True)
class AlgoConfig:
    name: str = "ddpg"
    """Learner: ddpg | td3 | sac."""
    hidden: int = 256
    """Units per hidden layer (actor and critic)."""
    depth: int = 3
    """Hidden layers (A.1: 3 for DDPG, A.2: 2 for SAC)."""
    actor_lr: float = 1e-3
    """Adam learning rate of the actor (traced)."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic(s) (traced)."""
    alpha_lr: float = 3e-4
    """SAC: Adam learning rate of log(temperature) (traced)."""
    gamma: float = 0.98
    """Discount factor (traced)."""
    polyak: float = 0.95
    """target <- polyak * target + (1 - polyak) * online at each target update (traced)."""
    target_update: str = "cycle"
    """When targets are averaged: once per 'cycle' (HER baselines, A.1) or every 'step' (TD3:
    every ``policy_delay``-th step, with its actor)."""
    batch_size: int = 256
    """Transitions per gradient update; scale with num_envs (module docstring)."""
    action_l2: float = 1.0
    """Coefficient of mean(actor_output^2) in the actor loss (the residual in residual mode)."""
    residual_scale: float | None = None
    """Residual mode: the env acts ``clip(f(s) + residual_scale * r, -1, 1)`` for the learner's
    action ``r`` in [-1, 1], so the residual can move each action dimension by at most this much
    (traced; in (0, 2]). The learner (actor, critic, exploration noise, the L2 penalty, SAC's
    entropy) works in r's units, as if the env's action were rescaled. null: 0.3 in residual
    mode, the bounded residual of docs/residual_recipe.md (over FetchPickAndPlace's sticky
    controller every actor epoch at 1.0 fell to 0.75 success, none at 0.3); unused from scratch."""
    random_eps: float = 0.3
    """DDPG/TD3 exploration: probability of a uniform random action."""
    noise_eps: float = 0.2
    """DDPG/TD3 exploration: std of the Gaussian action noise."""
    noise_spread: float = 0.0
    """DDPG/TD3 exploration spread over the training envs, in [0, 1] (traced): env i of N
    explores with both noises scaled by ``1 - noise_spread * (1 - i / (N - 1))``, so 0 is the
    same noise everywhere and 1 a linear ladder from a noise-free env to the full noise (Ape-X's
    per-actor epsilons, made linear). The noise-free end keeps the deterministic policy's own
    episodes in the buffer, which a grasp-and-carry controller loses under full noise."""
    policy_noise: float = 0.2
    """TD3: std of the target policy smoothing noise."""
    noise_clip: float = 0.5
    """TD3: clip of the target policy smoothing noise."""
    policy_delay: int = 2
    """TD3: the actor is updated every policy_delay critic updates."""
    init_alpha: float = 0.2
    """SAC: initial temperature (A.2: 0.2)."""
    learn_alpha: bool = True
    """SAC: learn the temperature towards target_entropy."""
    target_entropy: float | None = None
    """SAC: target entropy; None means -action_size."""
    log_std_min: float = -20.0
    """SAC: lower clip of the actor's log std (A.2)."""
    log_std_max: float = 2.0
    """SAC: upper clip of the actor's log std (A.2)."""
    init_log_std: float = 0.0
    """SAC: offset added to the actor's log std output, so at initialisation (last layer zero
    in residual mode) the Gaussian's std is exp(init_log_std) (0: std 1 before tanh)."""
    obs_clip: float = 200.0
    """Raw observations and goals are clipped to [-obs_clip, obs_clip] before normalising."""
    norm_clip: float = 5.0
    """Normalised inputs are clipped to [-norm_clip, norm_clip]."""
    norm_eps: float = 0.01
    """Lower bound of the normaliser's std."""
    residual: bool = False
    """Learn a residual on env.controller (last actor layer zero-initialised)."""
    effective_residual: bool = False
    """Residual mode: store and value the residual that acted, ``clip(f(s) + r, -1, 1) - f(s)``,
    instead of the actor's r, and train the actor (and the critic's target action) through that
    clip, with f recomputed on the sampled (HER-relabelled) observations. A dimension that the
    controller saturates then has no critic gradient, and the L2 penalty pulls its residual back
    (benchmarks/RESULTS.md, FetchPickAndPlace). For a stateful controller, f at replay
    is its fresh action (its initial state). Off: the classic RPL path, bit for bit."""
    observe_base: bool = False
    """Residual mode: the actor and the critic also see the controller's action f (the one it
    drew this step, in [-1, 1], unnormalised), so Q(s, f, r) values the executed action
    clip(f + r) and the residual can correct a stochastic or stateful controller's draw (e.g.
    Sticky's repeat). The buffer stores f and the controller's state after the step; at replay
    the next step's f is the controller on the next (relabelled) observation from that state.
    Off: the classic RPL path, bit for bit (benchmarks/NOTES.md, "What the critic sees")."""
    train_controller: bool = False
    """Residual mode: also learn the controller's tunable parameters through the actor loss
    (rpl_jax.controller_learning); needs a stateless controller with ranges."""
    controller_lr: float = 1e-3
    """Adam learning rate of the controller parameters when train_controller, a share of each
    parameter's range per step (rpl_jax.controller_params.to_unit; traced)."""
    target_min: float | None = None
    """Lower clip of the critic's TD target; null = none (traced). Sparse -1/0 rewards bound
    Q to [-1/(1-gamma), 0] (HER baselines' clip_return)."""
    target_max: float | None = None
    """Upper clip of the critic's TD target; null = none (traced)."""


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    num_envs: int = 2
    """Training envs stepped in parallel; each cycle collects one full episode per env."""
    num_eval_envs: int = 50
    """Deterministic evaluation episodes at the end of every evaluated epoch (A.1: 50). They
    are the first num_eval_envs episodes of ceil(num_eval_envs / num_envs) rollouts of the
    training envs (one rollout program per epoch), so a multiple of num_envs wastes none."""
    eval_every: int = 1
    """Evaluate after every this many epochs and after the last one; the other epochs log
    eval_success / eval_return as NaN and skip the evaluation's env steps (a ``lax.cond``).
    Training does not depend on it: the same seeds give the same parameters whatever it is."""
    eval_mode: str = "phase"
    """Where the evaluation episodes run. 'phase': after the epoch's cycles, as rollouts of the
    training envs (its own chain of episode_length control steps, scoring the epoch's final
    policy). 'ride': as num_eval_envs extra envs of each cycle's collection rollout, acting
    deterministically and never stored; the first cycle's score the policy the epoch STARTED
    with (the previous epoch's result, one epoch late) and add no chained steps, which is what
    a latency-bound GPU epoch pays for (docs/performance.md). Needs eval_every 1,
    train.devices 1, and neither residual training nor keep_best (they judge the epoch's own
    update). Training is the same as with 'phase': the exploring envs' resets, noise and
    controller draws are those of a rollout of them alone (tests/test_eval_ride.py)."""
    epochs: int = 50
    """Epochs (one jitted call each)."""
    cycles_per_epoch: int = 40
    """Collect-then-update cycles per epoch (A.1: 40)."""
    updates_per_cycle: int = 50
    """Gradient updates per cycle (A.1: 50 batches per cycle)."""
    buffer_size: int = 1_000_000
    """Replay capacity in transitions (rounded down to whole episodes)."""
    her_strategy: str = "future"
    """HER goal strategy: future | final | episode | none (none for non-goal tasks)."""
    her_k: float = 4.0
    """HER: relabelled goals per real one; relabel probability 1 - 1/(1+k)."""
    seed: int = 0
    """Seed of the first run; run i of --seeds N uses seed + i."""
    checkpoint_every: int = 10
    """Epochs between full-state checkpoints in RUN_DIR/checkpoints (the last epoch is always
    saved too); 0 disables checkpoints."""
    keep_best: bool = False
    """Also export each run's best-evaluated policy so far to RUN_DIR/policy_best/seed_<s>/
    (rpl_jax.best_policy): after every evaluated epoch whose eval_success beats the run's best,
    the end-of-epoch policy, its epoch and score. The score picked it, so it is optimistic:
    judge the policy by `rpl-jax eval RUN_DIR/policy_best`."""
    devices: int | str = 1
    """Devices the run is data-parallel over (rpl_jax.sharding): 1, N (the first N of
    jax.devices(), every host's after jax.distributed.initialize) or 'all'. num_envs,
    num_eval_envs and algo.batch_size must be divisible by it."""
    replay_shards: int | None = None
    """Independent replay rings, each fed by its own block of num_envs / shards envs and giving
    batch_size / shards transitions of every batch; null = one per device. A multiple of
    train.devices; fix it to get the same results on every device count that divides it."""


@dataclasses.dataclass(frozen=True)
class Config:
    env: EnvConfig = dataclasses.field(default_factory=EnvConfig)
    """Task and controller."""
    algo: AlgoConfig = dataclasses.field(default_factory=AlgoConfig)
    """Learner, networks and their coefficients."""
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)
    """Loop sizes, buffer, HER and seed."""


SECTIONS = {"env": EnvConfig, "algo": AlgoConfig, "train": TrainConfig}
_GATE = "the critic gate replaced the loss-settling burn-in (rpl_jax.critic_gate, docs/residual_recipe.md)"
_GUARD = "residual training judges every actor epoch by its critic guard (rpl_jax.critic_gate, docs/residual_recipe.md)"
RETIRED = {
    "algo.burn_in": "residual training always holds its actor until the critic predicts the controller's "
                    "return (rpl_jax.critic_gate, docs/residual_recipe.md)",
    **{f"algo.burn_in_{k}": _GATE for k in ("beta", "min_epochs", "max_epochs", "rule", "monitor")},
    "algo.accept_actor": _GUARD,
    "algo.accept_tol": _GUARD,
    "algo.actor_warmup": "a learning-rate ramp after the burn-in did not soften the drop it was meant for "
                         "(docs/residual_recipe.md)",
}
"""Removed keys and what replaced them: a config naming one gets this error, not a did-you-mean."""


def upgrade_resolved(raw: dict) -> dict:
    """A resolved config (an exported policy's, a checkpoint's) as this version reads it: the
    removed keys dropped (what they set is gone from training; acting never read them), and a
    residual bound that the file does not name set to 1.0, the default when it was written."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in raw.items()}
    for key in RETIRED:
        section, field = key.split(".")
        if isinstance(out.get(section), dict):
            out[section].pop(field, None)
    if isinstance(out.get("algo"), dict) and "residual_scale" not in out["algo"]:
        out["algo"]["residual_scale"] = 1.0
    return out


CHOICES = {
    "algo.name": ("ddpg", "td3", "sac"),
    "algo.target_update": ("cycle", "step"),
    "train.her_strategy": ("future", "final", "episode", "none"),
    "train.eval_mode": ("phase", "ride"),
}
_POSITIVE = ("algo.hidden", "algo.depth", "algo.batch_size", "algo.policy_delay", "algo.obs_clip",
             "algo.norm_clip", "algo.norm_eps", "train.num_envs", "train.num_eval_envs", "train.epochs",
             "train.eval_every",
             "train.cycles_per_epoch", "train.updates_per_cycle", "train.buffer_size")
_NON_NEGATIVE = ("algo.actor_lr", "algo.critic_lr", "algo.alpha_lr", "algo.action_l2", "algo.noise_eps",
                 "algo.policy_noise", "algo.noise_clip", "algo.init_alpha", "train.her_k",
                 "train.checkpoint_every", "algo.controller_lr")
_UNIT = ("algo.gamma", "algo.polyak", "algo.random_eps", "algo.noise_spread")


def _coerce(key: str, value: Any, hint: Any, errors: list[str]) -> Any:
    """Checks ``value`` against a field's type hint; ints are accepted for floats, and
    strings such as '3e-4' (which YAML 1.1 reads as text) for floats. A union such as
    ``int | str`` takes the first member that accepts the value."""
    optional = False
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        members = [h for h in typing.get_args(hint) if h is not type(None)]
        optional = len(members) < len(typing.get_args(hint))
        if optional and value is None:
            return None
        if len(members) > 1:
            for member in members:
                trial: list[str] = []
                out = _coerce(key, value, member, trial)
                if not trial:
                    return out
            names = " or ".join(m.__name__ for m in members)
            errors.append(f"{key}: expected {names}{' or null' if optional else ''}, got {type(value).__name__} {shown(value)}")
            return value
        hint = members[0]
    if hint is float:
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                pass
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if not math.isfinite(value):
                errors.append(f"{key}: must be finite, got {shown(value)}")
            return float(value)
    elif hint is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    elif hint is bool and isinstance(value, bool):
        return value
    elif hint is str and isinstance(value, str):
        return value
    elif hint is dict and isinstance(value, dict):
        return dict(value)
    name = getattr(hint, "__name__", str(hint))
    errors.append(f"{key}: expected {name}{' or null' if optional else ''}, got {type(value).__name__} {shown(value)}")
    return value


def _section(name: str, raw: Any, errors: list[str]):
    cls = SECTIONS[name]
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        errors.append(f"{name}: expected a mapping, got {type(raw).__name__}")
        return cls()
    hints = typing.get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls)}
    values = {}
    for key, value in raw.items():
        if f"{name}.{key}" in RETIRED:
            errors.append(f"{name}.{key}: removed: {RETIRED[f'{name}.{key}']}; delete the key")
            continue
        if key not in fields:
            errors.append(f"{name}.{shown(key, quote=False)}: unknown key{did_you_mean(key, fields)}; "
                          f"valid: {', '.join(sorted(fields))}")
            continue
        values[key] = _coerce(f"{name}.{key}", value, hints[key], errors)
    try:
        return cls(**values)
    except TypeError as e:  # only reachable through a coercion error already recorded
        errors.append(f"{name}: {e}")
        return cls()


def _value_errors(cfg: Config) -> list[str]:
    errors = []

    def get(key):
        section, field = key.split(".")
        return getattr(getattr(cfg, section), field)

    for key, allowed in CHOICES.items():
        if isinstance(get(key), str) and get(key) not in allowed:
            errors.append(f"{key}: {shown(get(key))} is not one of {', '.join(allowed)}{did_you_mean(get(key), allowed)}")
    checks = [(k, lambda v: v > 0, "must be > 0") for k in _POSITIVE]
    checks += [(k, lambda v: v >= 0, "must be >= 0") for k in _NON_NEGATIVE]
    checks += [(k, lambda v: 0 <= v <= 1, "must be in [0, 1]") for k in _UNIT]
    for key, ok, msg in checks:
        value = get(key)
        numeric = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        if numeric and not ok(value):
            errors.append(f"{key}: {msg}, got {shown(value)}")
    a, t = cfg.algo, cfg.train
    if isinstance(a.batch_size, int) and isinstance(t.buffer_size, int) and a.batch_size > t.buffer_size:
        errors.append(f"algo.batch_size: {a.batch_size} is larger than the buffer (train.buffer_size={t.buffer_size})")
    if isinstance(a.log_std_min, float) and isinstance(a.log_std_max, float) and a.log_std_min >= a.log_std_max:
        errors.append(f"algo.log_std_min: must be < algo.log_std_max, got {a.log_std_min} >= {a.log_std_max}")
    if (all(isinstance(v, float) for v in (a.log_std_min, a.log_std_max, a.init_log_std))
            and not a.log_std_min <= a.init_log_std <= a.log_std_max):
        errors.append(f"algo.init_log_std: must be in [algo.log_std_min, algo.log_std_max] = "
                      f"[{a.log_std_min}, {a.log_std_max}], got {a.init_log_std}")
    if isinstance(a.target_min, float) and isinstance(a.target_max, float) and a.target_min >= a.target_max:
        errors.append(f"algo.target_min: must be < algo.target_max, got {a.target_min} >= {a.target_max}")
    if a.name == "sac" and a.learn_alpha is True and isinstance(a.init_alpha, float) and a.init_alpha <= 0:
        errors.append("algo.init_alpha: must be > 0 when algo.learn_alpha is true")
    if a.name == "sac" and isinstance(a.noise_spread, float) and a.noise_spread != 0.0:
        errors.append(f"algo.noise_spread: {shown(a.noise_spread)} needs algo.name ddpg or td3 (SAC explores by sampling "
                      "its own policy and has no action noise to spread); use 0.0")
    if a.residual is True and cfg.env.controller is None:
        errors.append("algo.residual: true needs env.controller (the base policy)")
    if a.residual is False and cfg.env.controller is not None:
        errors.append(f"env.controller: {shown(cfg.env.controller)} is set but algo.residual is false")
    scale = a.residual_scale
    if isinstance(scale, (int, float)) and not isinstance(scale, bool):
        if not (math.isfinite(scale) and 0 < scale <= 2):
            errors.append(f"algo.residual_scale: must be in (0, 2] (the largest change the residual may make to an "
                          f"action in [-1, 1]), got {shown(scale)}")
        elif a.residual is not True:
            errors.append(f"algo.residual_scale: {shown(scale)} needs algo.residual: true (it scales the residual on "
                          "the controller's action); leave it null for from-scratch training")
    if a.residual is True and t.eval_every != 1:
        errors.append(f"train.eval_every: residual training needs 1 (the critic guard judges every actor epoch by "
                      f"the evaluation that closes it, rpl_jax.critic_gate), got {shown(t.eval_every)}")
    if a.train_controller is True and a.residual is not True:
        errors.append("algo.train_controller: true needs algo.residual: true (and env.controller)")
    if a.effective_residual is True and a.residual is not True:
        errors.append("algo.effective_residual: true needs algo.residual: true (and env.controller)")
    if a.effective_residual is True and a.train_controller is True:
        errors.append("algo.effective_residual: not supported together with algo.train_controller (the controller "
                      "loss has its own path through the clip); set one of them false")
    if t.eval_mode == "ride":
        ride = "train.eval_mode: 'ride' scores the policy an epoch started with"
        if t.eval_every != 1:
            errors.append(f"{ride} at no extra chained steps, so it needs train.eval_every 1, got {shown(t.eval_every)}")
        if a.residual is True:
            errors.append(f"{ride}, not the epoch's update that residual training's critic guard judges; "
                          "use eval_mode 'phase'")
        if t.keep_best is True:
            errors.append(f"{ride}, not the end-of-epoch policy that train.keep_best exports; use eval_mode 'phase'")
        if t.devices != 1:
            errors.append(f"train.eval_mode: 'ride' is not supported with train.devices {shown(t.devices)} yet (the riding "
                          "envs would break the env axis's split over devices); use 1 or eval_mode 'phase'")
    if a.observe_base is True and a.residual is not True:
        errors.append("algo.observe_base: true needs algo.residual: true (and env.controller)")
    if a.observe_base is True and a.train_controller is True:
        errors.append("algo.observe_base: not supported together with algo.train_controller (the actor's input "
                      "would depend on the learned parameters); set one of them false")
    if cfg.env.controller_params and cfg.env.controller is None:
        errors.append("env.controller_params: set but env.controller is null")
    return errors + _placement_errors(cfg)


def _placement_errors(cfg: Config) -> list[str]:
    """``train.devices`` / ``train.replay_shards`` values, and the divisibility checks that need
    no device count (``devices: all`` is checked by :mod:`rpl_jax.sharding` once it is known)."""
    t = cfg.train
    devices, shards = t.devices, t.replay_shards
    errors = []
    if isinstance(devices, str) and devices != "all" or isinstance(devices, int) and devices <= 0:
        errors.append(f"train.devices: must be a positive integer or 'all', got {shown(devices)}")
        devices = None
    if isinstance(shards, int) and shards <= 0:
        errors.append(f"train.replay_shards: must be a positive integer or null, got {shown(shards)}")
        shards = None
    if isinstance(devices, int) and isinstance(shards, int):
        errors += divisibility_errors(cfg, devices, shards)
    elif isinstance(devices, int):
        errors += divisibility_errors(cfg, devices, devices)
    elif isinstance(shards, int):
        errors += divisibility_errors(cfg, 1, shards)
    return errors


def divisibility_errors(cfg: Config, devices: int, shards: int) -> list[str]:
    """What a data-parallel layout of ``devices`` devices and ``shards`` replay shards needs:
    the env and batch sizes split evenly over both (``rpl_jax.sharding``)."""
    t, errors = cfg.train, []
    if shards % devices:
        errors.append(f"train.replay_shards: {shards} is not divisible by the device count {devices}")
    for key, value in (("train.num_envs", t.num_envs), ("train.num_eval_envs", t.num_eval_envs),
                       ("algo.batch_size", cfg.algo.batch_size)):
        if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
            continue
        if value % devices:
            errors.append(f"{key}: {value} is not divisible by the device count {devices} (train.devices)")
        elif key != "train.num_eval_envs" and value % shards:
            errors.append(f"{key}: {value} is not divisible by the replay shard count {shards} (train.replay_shards)")
    return errors


def _env_errors(cfg: Config) -> list[str]:
    import envs  # the registry imports no task module

    if cfg.env.name not in envs.names():
        return [f"env.name: unknown env {shown(cfg.env.name)}{did_you_mean(cfg.env.name, envs.names())}; "
                f"valid: {', '.join(envs.names())}"]
    ctrls = envs.controller_names(cfg.env.name)
    if cfg.env.controller is not None and cfg.env.controller not in ctrls:
        return [f"env.controller: unknown controller {shown(cfg.env.controller)} for {cfg.env.name}"
                f"{did_you_mean(cfg.env.controller, ctrls)}; valid: {', '.join(ctrls) or '(none)'}"]
    if cfg.env.controller is None or not (cfg.env.controller_params or cfg.algo.train_controller is True):
        return []
    # A controller_params that is not a mapping was reported by _coerce ("expected dict").
    params = cfg.env.controller_params if isinstance(cfg.env.controller_params, dict) else {}
    from rpl_jax.controller_params import param_errors  # imports jax: only when needed

    ctrl = envs.make_controller(cfg.env.name, cfg.env.controller)
    errors = [f"env.controller_params: {e}" for e in param_errors(ctrl, params)]
    if cfg.algo.train_controller is True and (ctrl.stateful or not ctrl.ranges):
        errors.append(f"algo.train_controller: controller {shown(ctrl.name)} must be stateless with tunable "
                      f"parameters (stateful: {ctrl.stateful}, ranges: {sorted(ctrl.ranges)})")
    return errors


def from_dict(raw: Any, *, check_env: bool = True, check_task: Callable[[EnvConfig], str | None] | None = None) -> Config:
    """Validates a nested mapping into a :class:`Config`; raises ONE ``ValueError`` listing
    every problem. ``check_env`` also checks env/controller names against ``envs``;
    ``check_task(env_cfg) -> error or None`` (e.g. building the task with ``envs.make``, which
    validates its options) runs when the env section is valid and has overrides, so that
    task-option errors are reported with all the others."""
    errors: list[str] = []
    raw = {} if raw is None else raw
    if not isinstance(raw, dict):
        raise ValueError(f"config must be a mapping, got {type(raw).__name__}")
    for key in raw:
        if key not in SECTIONS:
            errors.append(f"{shown(key, quote=False)}: unknown section{did_you_mean(key, SECTIONS)}; "
                          f"valid: {', '.join(SECTIONS)}")
    sections = {name: _section(name, raw.get(name), errors) for name in SECTIONS}
    cfg = Config(**sections)
    errors += _value_errors(cfg)
    env_typed = isinstance(cfg.env.name, str) and isinstance(cfg.env.controller, (str, type(None)))
    env_ok = env_typed and isinstance(cfg.env.overrides, dict) and not any(e.startswith("env") for e in errors)
    if check_env and env_typed:
        env_errors = _env_errors(cfg)
        errors += env_errors
        env_ok = env_ok and not env_errors
    if check_task is not None and env_ok and cfg.env.overrides:
        task_error = check_task(cfg.env)
        if task_error:
            errors.append(f"env.overrides: {task_error}")
    if errors:
        raise ValueError(f"{len(errors)} config error(s):\n  " + "\n  ".join(errors))
    return cfg


def apply_overrides(raw: dict, overrides: Iterable[str]) -> dict:
    """``["algo.actor_lr=3e-4", "env.overrides.reward_type=dense"]`` applied to a nested
    mapping (values parsed as YAML). Returns a new mapping."""
    raw = to_nested(raw)
    errors = []
    for item in overrides:
        path, sep, text = item.partition("=")
        keys = [k.strip() for k in path.split(".")]  # ' train . epochs' is train.epochs
        if not sep or len(keys) < 2 or not all(keys):
            errors.append(f"--set {shown(item)}: expected SECTION.KEY=VALUE")
            continue
        node = raw
        for k in keys[:-1]:
            child = node.get(k)
            if child is None:
                child = node[k] = {}
            if not isinstance(child, dict):
                errors.append(f"--set {shown(item)}: {k} is not a mapping")
                break
            node = child
        else:
            try:
                node[keys[-1]] = yaml_value(text, f"--set {path.strip()}")
            except ValueError as e:
                errors.append(str(e))
    if errors:
        raise ValueError(f"{len(errors)} override error(s):\n  " + "\n  ".join(errors))
    return raw


def to_nested(cfg: Config | dict) -> dict:
    """A deep copy as plain nested dicts (for YAML dumps and overrides)."""
    if isinstance(cfg, Config):
        return dataclasses.asdict(cfg)
    return {k: to_nested(v) if isinstance(v, dict) else v for k, v in cfg.items()}


# YAML 1.1 (PyYAML) reads a number with an exponent but no dot, or an unsigned exponent
# ("5e-1", "1e3", "1.0e3"), as a string; YAML 1.2 and Python read it as a float. The project's
# loader reads it as a float wherever a config value is read (files, --set, sweep grids, the
# accelerator block), and its dumper quotes a string of that form so that it reads back as one.
_EXP_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")
_MERGE_TAG = "tag:yaml.org,2002:merge"


class DuplicateKeyError(yaml.constructor.ConstructorError):
    """A mapping names one key twice (PyYAML would keep the last value silently)."""

    def __init__(self, key: Any, first: yaml.Mark, again: yaml.Mark):
        super().__init__(None, None, f"duplicate key {shown(key)}", again)
        self.key, self.first, self.again = key, (first.line + 1, first.column + 1), (again.line + 1, again.column + 1)


class Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that reads exponent floats such as ``5e-1`` as floats and refuses
    a mapping that repeats a key (:class:`DuplicateKeyError`)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            first: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == _MERGE_TAG:  # '<<: *base' keys may be overridden: not duplicates
                    continue
                try:
                    key = self.construct_object(key_node, deep=True)
                    hash(key)
                except (TypeError, yaml.YAMLError):
                    continue  # an unhashable key: the base class reports it
                if key in first:
                    raise DuplicateKeyError(key, first[key], key_node.start_mark)
                first[key] = key_node.start_mark
        return super().construct_mapping(node, deep=deep)


class Dumper(yaml.SafeDumper):
    """``yaml.SafeDumper`` whose plain scalars read back through :class:`Loader` unchanged."""


for _cls in (Loader, Dumper):
    _cls.add_implicit_resolver("tag:yaml.org,2002:float", _EXP_FLOAT, list("-+0123456789."))


def safe_dump(data: Any, **kwargs) -> str:
    """``yaml.safe_dump`` with :class:`Dumper` (what :func:`yaml_value` / :func:`read_yaml` read back)."""
    return yaml.dump(data, Dumper=Dumper, **kwargs)


def _duplicate(e: DuplicateKeyError) -> str:
    return (f"duplicate key {shown(e.key)} at line {e.again[0]}, column {e.again[1]} (first at line {e.first[0]}, "
            f"column {e.first[1]}); a key may appear once per mapping")


def yaml_value(text: str, what: str) -> Any:
    """``text`` parsed as YAML by :class:`Loader` (a ``--set`` value, an inline mapping); a
    syntax error or a repeated key is a ``ValueError`` naming ``what`` and the text."""
    try:
        return yaml.load(text, Loader=Loader)
    except DuplicateKeyError as e:
        raise ValueError(f"{what}: {shown(text)}: {_duplicate(e)}") from None
    except yaml.YAMLError as e:
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ValueError(f"{what}: {shown(text)} is not valid YAML ({problem})") from None
    except RecursionError:
        raise ValueError(f"{what}: {shown(text)} is nested too deeply to read") from None


def read_yaml(path: str) -> Any:
    """A YAML file's content (read by :class:`Loader`); a missing or unreadable file, one that
    is not UTF-8, a YAML syntax error or a repeated mapping key is a ``ValueError`` naming
    the file."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise ValueError(f"cannot read {path}: {e.strerror}") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data[:e.start].count(b"\n") + 1
        raise ValueError(f"{path}: not UTF-8 text (byte 0x{data[e.start]:02x} at line {line}, byte offset "
                         f"{e.start}); save the file as UTF-8") from None
    stream = io.StringIO(text)
    stream.name = path  # YAML's error marks name the file
    try:
        return yaml.load(stream, Loader=Loader)
    except DuplicateKeyError as e:
        raise ValueError(f"{path}: {_duplicate(e)}") from None
    except yaml.YAMLError as e:
        raise ValueError(f"{path} is not valid YAML: {e}") from None
    except RecursionError:
        raise ValueError(f"{path}: nested too deeply to read (is it a config file?)") from None


# Optional top-level block of a config file: ``SECTION.KEY: value`` overrides applied when
# JAX runs on an accelerator (GPU/TPU), so one file is sized for a CPU and for a GPU.
ACCELERATOR = "accelerator"


# Optional top-level key of a config file: the path (relative to the file) of a config it
# extends. The file's own sections and ``accelerator:`` entries win key by key over the base's;
# the merged ``accelerator:`` block then applies on an accelerator as for any file.
BASE = "base"


def _merge(base: dict, child: dict) -> dict:
    """``child`` over ``base``: mappings (sections, ``accelerator:``, ``env.overrides``...)
    merge key by key, anything else is replaced."""
    out = dict(base)
    for k, v in child.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def read_config(path: str, _chain: tuple[str, ...] = ()) -> dict:
    """A config file's content with its ``base:`` chain merged in (no validation yet)."""
    real = os.path.realpath(path)
    if real in _chain:
        cycle = " -> ".join(list(_chain[_chain.index(real):]) + [real])
        raise ValueError(f"{path}: base: configs extend each other in a cycle: {cycle}")
    raw = read_yaml(path)
    if raw is None:
        raise ValueError(f"{path}: the config file is empty (a config names at least its env; see configs/)")
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: a config must be a mapping, got {type(raw).__name__}")
    if BASE not in raw:
        return raw
    raw = dict(raw)
    base = raw.pop(BASE)
    if not isinstance(base, str) or not base:
        raise ValueError(f"{path}: base: expected the path of a config file (relative to {path}), got {shown(base)}")
    return _merge(read_config(os.path.join(os.path.dirname(path), base), _chain + (real,)), raw)


def load(path: str | None, overrides: Iterable[str] = (), *, check_env: bool = True,
         check_task: Callable[[EnvConfig], str | None] | None = None, backend: str | None = None) -> Config:
    """Reads a YAML file (or defaults when ``path`` is None) with its ``base:`` chain,
    applies overrides, validates (see :func:`from_dict` and :func:`resolve`)."""
    raw = {} if path is None else read_config(path)
    return resolve(raw, overrides, check_env=check_env, check_task=check_task, backend=backend)


def resolve(raw: dict, overrides: Iterable[str] = (), *, check_env: bool = True,
            check_task: Callable[[EnvConfig], str | None] | None = None, backend: str | None = None) -> Config:
    """The :class:`Config` of a config file's content ``raw``: the ``accelerator:`` block
    applied when JAX runs on an accelerator, then ``overrides`` (``KEY=VALUE``, they win).
    ``backend`` ("cpu", "gpu", ...) names the platform instead of asking JAX's default
    backend, which starts one (a multi-host run validates its config before joining)."""
    raw = dict(raw)
    accel = raw.pop(ACCELERATOR, None)
    overrides = list(overrides)
    if accel is None:
        return from_dict(apply_overrides(raw, overrides), check_env=check_env, check_task=check_task)
    if not isinstance(accel, dict) or not all(isinstance(k, str) for k in accel):
        raise ValueError(f"{ACCELERATOR}: expected a mapping of SECTION.KEY: value, got {shown(accel)}")
    accel_overrides = [f"{k}={safe_dump(v, default_flow_style=True).strip().removesuffix('...').strip()}"
                       for k, v in accel.items()]
    # Both variants are validated wherever the file is loaded; the user's --set wins in both.
    on_accel = from_dict(apply_overrides(raw, accel_overrides + overrides), check_env=check_env, check_task=check_task)
    on_cpu = from_dict(apply_overrides(raw, overrides), check_env=check_env, check_task=check_task)
    if backend is None:
        backend = default_backend()
    return on_cpu if backend == "cpu" else on_accel


def _accelerator_plugin_installed() -> bool:
    """Whether a JAX accelerator backend could be loaded: a PJRT plugin (the ``jax_plugins``
    namespace package or entry point group, as jax finds them: CUDA, ROCm, Metal...) or libtpu.
    Found by name, without importing anything."""
    import importlib.metadata
    import importlib.util

    if importlib.util.find_spec("libtpu") is not None:
        return True
    try:
        if importlib.util.find_spec("jax_plugins") is not None:
            return True
    except (ImportError, ValueError):
        pass
    return bool(importlib.metadata.entry_points(group="jax_plugins"))


def default_backend() -> str:
    """``jax.default_backend()``, without importing jax (about 1 s) where the answer can only be
    "cpu": ``JAX_PLATFORMS`` names the CPU first, or no accelerator plugin is installed
    (:func:`_accelerator_plugin_installed`). A process that already imported jax asks it."""
    import sys

    if "jax" not in sys.modules:
        platforms = os.environ.get("JAX_PLATFORMS", "").strip()
        if platforms.split(",")[0].strip().lower() == "cpu" or not (platforms or _accelerator_plugin_installed()):
            return "cpu"
    import jax

    return jax.default_backend()


def dump(cfg: Config) -> str:
    """The resolved config as YAML."""
    return safe_dump(to_nested(cfg), sort_keys=False)


# Config keys that only set traced coefficients (see :func:`hparams`): a sweep vmaps over them.
TRACED_KEYS = ("algo.gamma", "algo.polyak", "algo.actor_lr", "algo.critic_lr", "algo.alpha_lr", "algo.action_l2",
               "algo.random_eps", "algo.noise_eps", "algo.noise_spread", "algo.policy_noise", "algo.noise_clip",
               "algo.init_alpha", "algo.target_entropy", "train.her_k", "algo.obs_clip", "algo.norm_clip",
               "algo.controller_lr", "algo.target_min", "algo.target_max", "algo.residual_scale")
# Keys that change neither shapes, coefficients nor the training itself: how long a run is and
# how often it is saved and evaluated, and what it exports.
RUN_KEYS = ("train.epochs", "train.checkpoint_every", "train.eval_every", "train.keep_best")
# Keys that say how a run is spread over devices. What they change in the state (the replay
# shard count) is checked from the resolved layout (rpl_jax.checkpoint), not the static hash,
# so a run with pinned replay_shards resumes on another device count.
PLACEMENT_KEYS = ("train.devices", "train.replay_shards")


def flat(cfg: Config) -> dict:
    """``{"algo.hidden": 256, ..., "env.overrides": {...}}``: one entry per config field."""
    return {f"{name}.{f.name}": getattr(getattr(cfg, name), f.name)
            for name, cls in SECTIONS.items() for f in dataclasses.fields(cls)}


def static_config(cfg: Config) -> dict:
    """The fields that fix shapes and the compiled structure (everything but
    :data:`TRACED_KEYS`, :data:`RUN_KEYS`, :data:`PLACEMENT_KEYS` and the seed): runs that
    agree on them (and on the placement) share one compiled, vmapped epoch."""
    skip = set(TRACED_KEYS) | set(RUN_KEYS) | set(PLACEMENT_KEYS) | {"train.seed"}
    return {k: v for k, v in flat(cfg).items() if k not in skip}


def static_hash(cfg: Config) -> str:
    """A short sha256 of :func:`static_config` (stored in checkpoints)."""
    text = json.dumps(static_config(cfg), sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


RESIDUAL_SCALE = 0.3
"""``algo.residual_scale`` when null in residual mode (docs/residual_recipe.md)."""


def residual_scale(a: AlgoConfig) -> float:
    """The residual bound in force: ``algo.residual_scale``, or :data:`RESIDUAL_SCALE` when
    null in residual mode (1.0, unused, from scratch)."""
    if a.residual_scale is not None:
        return a.residual_scale
    return RESIDUAL_SCALE if a.residual else 1.0


def hparams(cfg: Config, action_size: int) -> HParams:
    """The traced coefficients of ``cfg`` as float32 scalars."""
    import jax.numpy as jnp

    from rpl_jax.algos.common import HParams
    from rpl_jax.her import relabel_p

    a, t = cfg.algo, cfg.train
    values = {
        "gamma": a.gamma,
        "polyak": a.polyak,
        "actor_lr": a.actor_lr,
        "critic_lr": a.critic_lr,
        "alpha_lr": a.alpha_lr,
        "action_l2": a.action_l2,
        "residual_scale": residual_scale(a),
        "random_eps": a.random_eps,
        "noise_eps": a.noise_eps,
        "noise_spread": a.noise_spread,
        "policy_noise": a.policy_noise,
        "noise_clip": a.noise_clip,
        "init_alpha": a.init_alpha,
        "target_entropy": -float(action_size) if a.target_entropy is None else a.target_entropy,
        "her_p": 0.0 if t.her_strategy == "none" else relabel_p(t.her_k),
        "obs_clip": a.obs_clip,
        "norm_clip": a.norm_clip,
        "controller_lr": a.controller_lr,
        "target_min": -math.inf if a.target_min is None else a.target_min,
        "target_max": math.inf if a.target_max is None else a.target_max,
    }
    return HParams(**{k: jnp.asarray(v, jnp.float32) for k, v in values.items()})
