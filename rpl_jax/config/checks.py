"""Validation of a config: types, the per-field choices and ranges of the schema, the
cross-field rules (one function per feature, listed in :data:`RULES`) and the checks against
the task registry. :func:`from_dict` reports every error at once, in one ``ValueError``."""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, Callable

from envs.validation import did_you_mean, shown
from rpl_jax.config.schema import (MOVED, RETIRED, SECTIONS, SPECS, AlgoConfig, Config, EnvConfig, init_log_std, subsection,
                                    value_of)


def _numeric(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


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


def _section(name: str, cls: type, raw: Any, errors: list[str]):
    """The section ``cls`` named ``name`` (``"train"``, ``"train.eval"``) from its mapping, its
    nested sections read the same way: unknown, removed and moved keys and wrong types go to ``errors``."""
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        errors.append(f"{name}: expected a mapping, got {type(raw).__name__}")
        return cls()
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    values = {}
    for key, value in raw.items():
        full = f"{name}.{key}"
        if full in RETIRED:
            errors.append(f"{full}: removed: {RETIRED[full]}; delete the key")
        elif full in MOVED:
            errors.append(f"{full}: moved to {MOVED[full]}")
        elif key not in fields:
            errors.append(f"{name}.{shown(key, quote=False)}: unknown key{did_you_mean(key, fields)}; "
                          f"valid: {', '.join(sorted(fields))}")
        elif subsection(fields[key]):
            values[key] = _section(full, subsection(fields[key]), value, errors)
        else:
            values[key] = _coerce(full, value, hints[key], errors)
    try:
        return cls(**values)
    except TypeError as e:  # only reachable through a coercion error already recorded
        errors.append(f"{name}: {e}")
        return cls()


def field_errors(cfg: Config) -> list[str]:
    """Each field against its own metadata: a string among its choices, a number in its range."""
    errors = []
    for key, spec in SPECS.items():
        value = value_of(cfg, key)
        if spec.choices and isinstance(value, str) and value not in spec.choices:
            errors.append(f"{key}: {shown(value)} is not one of {', '.join(spec.choices)}"
                          f"{did_you_mean(value, spec.choices)}")
        if spec.range and _numeric(value) and math.isfinite(value) and not spec.range.ok(value):
            errors.append(f"{key}: must be {spec.range.text}, got {shown(value)}")
    return errors


def constrains(docs: dict[str, str]) -> Callable:
    """Marks a check with what it asks of each key it concerns (``docs``, one phrase per key),
    which the config reference lists beside the key's choices and range."""
    def mark(check: Callable) -> Callable:
        check.docs = docs
        return check

    return mark


# Cross-field rules, one feature each: ``rule(cfg) -> [error, ...]``, registered in RULES below.
# A rule compares only values of the right type: a wrong type was reported while coercing.

@constrains({"algo.batch_size": "<= `train.buffer_size`"})
def _replay_rules(cfg: Config) -> list[str]:
    a, t = cfg.algo, cfg.train
    if isinstance(a.batch_size, int) and isinstance(t.buffer_size, int) and a.batch_size > t.buffer_size:
        return [f"algo.batch_size: {a.batch_size} is larger than the buffer (train.buffer_size={t.buffer_size})"]
    return []


@constrains({"algo.sac.log_std_min": "< `algo.sac.log_std_max`",
             "algo.sac.init_log_std": "in [`algo.sac.log_std_min`, `algo.sac.log_std_max`]",
             "algo.sac.init_alpha": "> 0 with `algo.name: sac` and `algo.sac.learn_alpha: true`"})
def _sac_rules(cfg: Config) -> list[str]:
    a, errors = cfg.algo, []
    sac = a.sac
    lo, hi = sac.log_std_min, sac.log_std_max
    if isinstance(lo, float) and isinstance(hi, float) and lo >= hi:
        errors.append(f"algo.sac.log_std_min: must be < algo.sac.log_std_max, got {lo} >= {hi}")
    std0 = init_log_std(a) if sac.init_log_std is None else sac.init_log_std
    if all(isinstance(v, float) for v in (lo, hi, std0)) and not lo <= std0 <= hi:
        shown = sac.init_log_std if sac.init_log_std is not None else f"null (in force: {std0:.3f})"
        errors.append(f"algo.sac.init_log_std: must be in [algo.sac.log_std_min, algo.sac.log_std_max] = "
                      f"[{lo}, {hi}], got {shown}")
    if a.name == "sac" and sac.learn_alpha is True and isinstance(sac.init_alpha, float) and sac.init_alpha <= 0:
        errors.append("algo.sac.init_alpha: must be > 0 when algo.sac.learn_alpha is true")
    return errors


@constrains({"env.controller": "set exactly when `algo.residual` is true",
             "algo.residual": "true needs `env.controller`",
             "algo.residual_scale": "(0, 2] or null; a number needs `algo.residual: true`"})
def _residual_rules(cfg: Config) -> list[str]:
    a, errors = cfg.algo, []
    if a.residual is True and cfg.env.controller is None:
        errors.append("algo.residual: true needs env.controller (the base policy)")
    if a.residual is False and cfg.env.controller is not None:
        errors.append(f"env.controller: {shown(cfg.env.controller)} is set but algo.residual is false")
    scale = a.residual_scale
    if _numeric(scale):  # NaN included: out of range
        if not (math.isfinite(scale) and 0 < scale <= 2):
            errors.append(f"algo.residual_scale: must be in (0, 2] (the largest change the residual may make to an "
                          f"action in [-1, 1]), got {shown(scale)}")
        elif a.residual is not True:
            errors.append(f"algo.residual_scale: {shown(scale)} needs algo.residual: true (it scales the residual on "
                          "the controller's action); leave it null for from-scratch training")
    return errors


@constrains({"algo.train_controller": "true needs `algo.residual: true`"})
def _train_controller_rules(cfg: Config) -> list[str]:
    a = cfg.algo
    if a.train_controller is True and a.residual is not True:
        return ["algo.train_controller: true needs algo.residual: true (and env.controller)"]
    return []


@constrains({"env.controller_params": "needs `env.controller`"})
def _controller_params_rules(cfg: Config) -> list[str]:
    if cfg.env.controller_params and cfg.env.controller is None:
        return ["env.controller_params: set but env.controller is null"]
    return []


@constrains({"train.devices": "a positive integer or `all`",
             "train.replay_shards": "a positive integer or null; a multiple of `train.devices`",
             "train.num_envs": "divisible by `train.devices` and by the replay shard count",
             "train.eval.envs": "divisible by `train.devices`",
             "algo.batch_size": "divisible by `train.devices` and by the replay shard count"})
def _placement_rules(cfg: Config) -> list[str]:
    """``train.devices`` / ``train.replay_shards`` values, and the divisibility checks that need
    no device count (``devices: all`` is checked by :mod:`rpl_jax.sharding` once it is known)."""
    devices, shards = cfg.train.devices, cfg.train.replay_shards
    errors = []
    if isinstance(devices, str) and devices != "all" or isinstance(devices, int) and devices <= 0:
        errors.append(f"train.devices: must be a positive integer or 'all', got {shown(devices)}")
        devices = None
    if isinstance(shards, int) and shards <= 0:
        errors.append(f"train.replay_shards: must be a positive integer or null, got {shown(shards)}")
        shards = None
    if isinstance(devices, int) or isinstance(shards, int):
        devices = devices if isinstance(devices, int) else 1
        errors += divisibility_errors(cfg, devices, shards if isinstance(shards, int) else devices)
    return errors


def divisibility_errors(cfg: Config, devices: int, shards: int) -> list[str]:
    """What a data-parallel layout of ``devices`` devices and ``shards`` replay shards needs:
    the env and batch sizes split evenly over both (``rpl_jax.sharding``)."""
    t, errors = cfg.train, []
    if shards % devices:
        errors.append(f"train.replay_shards: {shards} is not divisible by the device count {devices}")
    for key, value in (("train.num_envs", t.num_envs), ("train.eval.envs", t.eval.envs),
                       ("algo.batch_size", cfg.algo.batch_size)):
        if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
            continue
        if value % devices:
            errors.append(f"{key}: {value} is not divisible by the device count {devices} (train.devices)")
        elif key != "train.eval.envs" and value % shards:
            errors.append(f"{key}: {value} is not divisible by the replay shard count {shards} (train.replay_shards)")
    return errors


@constrains({"train.eval.mode": "`ride` needs `train.eval.every: 1`, `train.devices: 1`, `algo.residual: false` "
                                "and `train.keep_best: false`",
             "train.eval.every": "1 when `algo.residual` is true or `train.eval.mode` is `ride`",
             "train.keep_best": "not with `train.eval.mode: ride`",
             "train.devices": "1 with `train.eval.mode: ride`"})
def _eval_rules(cfg: Config) -> list[str]:
    """What the evaluation (``train.eval``) needs of the run: residual training judges every
    epoch by it; the riding evaluation scores the policy an epoch started with."""
    t, e, errors = cfg.train, cfg.train.eval, []
    if cfg.algo.residual is True and e.every != 1:
        errors.append(f"train.eval.every: residual training needs 1 (the evaluation guard judges every actor epoch by "
                      f"the evaluation that closes it, rpl_jax.critic_gate), got {shown(e.every)}")
    if e.mode != "ride":
        return errors
    ride = "train.eval.mode: 'ride' scores the policy an epoch started with"
    if e.every != 1:
        errors.append(f"{ride} at no extra chained steps, so it needs train.eval.every 1, got {shown(e.every)}")
    if cfg.algo.residual is True:
        errors.append(f"{ride}, not the epoch's update that residual training's evaluation guard judges; "
                      "use train.eval.mode 'phase'")
    if t.keep_best is True:
        errors.append(f"{ride}, not the end-of-epoch policy that train.keep_best exports; use train.eval.mode 'phase'")
    if t.devices != 1:
        errors.append(f"train.eval.mode: 'ride' is not supported with train.devices {shown(t.devices)} yet (the riding "
                      "envs would break the env axis's split over devices); use 1 or train.eval.mode 'phase'")
    return errors


RULES: tuple[Callable[[Config], list[str]], ...] = (
    _replay_rules, _sac_rules, _residual_rules, _train_controller_rules,
    _controller_params_rules, _placement_rules, _eval_rules)
"""Every cross-field rule, in the order its errors are listed."""


def value_errors(cfg: Config) -> list[str]:
    """What is wrong with the values of a typed config, without the task registry."""
    return field_errors(cfg) + [error for rule in RULES for error in rule(cfg)]


@constrains({"env.name": "a registered task (see [Tasks and controllers](#tasks-and-controllers))",
             "env.controller": "a controller of `env.name`, or null"})
def _registry_errors(cfg: Config) -> list[str]:
    import envs  # the registry imports no task module

    if cfg.env.name not in envs.names():
        return [f"env.name: unknown env {shown(cfg.env.name)}{did_you_mean(cfg.env.name, envs.names())}; "
                f"valid: {', '.join(envs.names())}"]
    ctrls = envs.controller_names(cfg.env.name)
    if cfg.env.controller is not None and cfg.env.controller not in ctrls:
        return [f"env.controller: unknown controller {shown(cfg.env.controller)} for {cfg.env.name}"
                f"{did_you_mean(cfg.env.controller, ctrls)}; valid: {', '.join(ctrls) or '(none)'}"]
    return []


def trainable_controller_errors(algo: AlgoConfig, ctrl: Any) -> list[str]:
    """``algo.train_controller`` needs a stateless controller with tunable parameters; checked
    on the registry's controller here and on the one :func:`rpl_jax.train.make_setup` is given."""
    if algo.train_controller is not True or ctrl is not None and not ctrl.stateful and ctrl.ranges:
        return []
    got = "none" if ctrl is None else (f"controller {shown(ctrl.name)} (stateful: {ctrl.stateful}, "
                                       f"ranges: {sorted(ctrl.ranges)})")
    return [f"algo.train_controller: true needs a stateless controller with tunable parameters, got {got}"]


@constrains({"env.controller_params": "names and ranges of the controller's tunable parameters",
             "algo.train_controller": "a stateless controller with tunable parameters when true"})
def _controller_errors(cfg: Config) -> list[str]:
    """The registry's controller against ``env.controller_params`` and ``algo.train_controller``."""
    import envs

    if cfg.env.controller is None or not (cfg.env.controller_params or cfg.algo.train_controller is True):
        return []
    # A controller_params that is not a mapping was reported by _coerce ("expected dict").
    params = cfg.env.controller_params if isinstance(cfg.env.controller_params, dict) else {}
    from rpl_jax.controller_params import param_errors  # imports jax: only when needed

    ctrl = envs.make_controller(cfg.env.name, cfg.env.controller)
    return [f"env.controller_params: {e}" for e in param_errors(ctrl, params)] + trainable_controller_errors(
        cfg.algo, ctrl)


def _env_errors(cfg: Config) -> list[str]:
    errors = _registry_errors(cfg)
    return errors or _controller_errors(cfg)


@constrains({"env.overrides": "the task's options; checked by building the task before anything compiles"})
def _task_errors(cfg: Config, check_task: Callable[[EnvConfig], str | None]) -> list[str]:
    error = check_task(cfg.env)
    return [f"env.overrides: {error}"] if error else []


DOCUMENTED = (_registry_errors, _controller_errors, _task_errors, *RULES)
"""Every check that says what it asks of a key (:func:`constrains`), in the reference's order."""


def constraint_docs() -> dict[str, str]:
    """``{key: "what the checks ask of it; ..."}`` over :data:`DOCUMENTED`."""
    out: dict[str, list[str]] = {}
    for check in DOCUMENTED:
        for key, text in check.docs.items():
            if key not in SPECS:
                raise ValueError(f"{check.__name__} documents {key}, not a config key")
            out.setdefault(key, []).append(text)
    return {key: "; ".join(texts) for key, texts in out.items()}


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
    cfg = Config(**{name: _section(name, cls, raw.get(name), errors) for name, cls in SECTIONS.items()})
    errors += value_errors(cfg)
    env_typed = isinstance(cfg.env.name, str) and isinstance(cfg.env.controller, (str, type(None)))
    env_ok = env_typed and isinstance(cfg.env.overrides, dict) and not any(e.startswith("env") for e in errors)
    if check_env and env_typed:
        env_errors = _env_errors(cfg)
        errors += env_errors
        env_ok = env_ok and not env_errors
    if check_task is not None and env_ok and cfg.env.overrides:
        errors += _task_errors(cfg, check_task)
    if errors:
        raise ValueError(f"{len(errors)} config error(s):\n  " + "\n  ".join(errors))
    return cfg
