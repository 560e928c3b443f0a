"""The config schema: the sections ``env``, ``algo``, ``train`` as frozen dataclasses whose fields
carry their own metadata (role, allowed values, range, how a traced value enters ``HParams``),
and what is derived from it: the key sets, :func:`static_hash` and :func:`hparams`.
Defaults are the Residual Policy Learning report's appendix A.1 (DDPG + HER).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from typing import TYPE_CHECKING, Any, Callable, NamedTuple

if TYPE_CHECKING:  # jax is imported lazily: validating a config must not wait for it
    from rpl_jax.algos.common import HParams

SIZING = """\
One cycle collects ``num_envs * T`` transitions (A.1 with 2 envs: 100 per cycle for 50 updates of
256, a replay ratio of ~128 sampled per new transition). With 4096 envs a cycle brings 204,800 new
transitions, so keep the ratio sane by raising ``algo.batch_size`` (e.g. 4096-16384; larger
batches are nearly free on an accelerator) and ``train.updates_per_cycle`` together, and lower
``cycles_per_epoch``; ``buffer_size`` must then hold many cycles (>= 20 x num_envs x T).
``train.her.k``, ``gamma`` and the learning rates need not change; polyak is per target update (see
``target_update``). The ratio decides how many env steps success takes: measured, 26 -> 102
replays cut FetchReach's env steps to 0.9 by 1.5-2.5x (DDPG, TD3, SAC), and 20 -> 80 doubled
FetchPickAndPlace's progress per env step from scratch (``benchmarks/NOTES.md``, "The
update-to-data ratio")."""
"""Sizing a run for thousands of envs (``T``: the task's episode length)."""

# What a key changes, which decides what it takes to change it (see static_config and sweeps).
STATIC, TRACED, RUN, PLACEMENT, SEED = "static", "traced", "run", "placement", "seed"
ROLES = {
    STATIC: "shapes or the compiled structure: runs that differ in it compile apart",
    TRACED: "a coefficient of `HParams`: a sweep vmaps over it in one compiled call",
    RUN: "how long a run is, how often it is saved and evaluated, what it exports",
    PLACEMENT: "how a run is spread over devices; a run resumes on another layout",
    SEED: "the first run's seed; the seeds of one call are vmapped",
}


class Range(NamedTuple):
    """A bound on a number: ``text`` reads after "must be" (``"> 0"``), ``ok(value)`` checks it."""

    text: str
    ok: Callable[[float], bool]


POSITIVE = Range("> 0", lambda v: v > 0)
NON_NEGATIVE = Range(">= 0", lambda v: v >= 0)
UNIT = Range("in [0, 1]", lambda v: 0 <= v <= 1)


class HParam(NamedTuple):
    """How a traced key enters :class:`~rpl_jax.algos.common.HParams`: as the field ``name``
    (the key's own name when None), valued ``convert(value, cfg, action_size)`` (the value
    itself when None)."""

    name: str | None = None
    convert: Callable[[Any, Any, int], float] | None = None


@dataclasses.dataclass(frozen=True)
class Spec:
    """The metadata of one config field (:func:`field`)."""

    role: str = STATIC
    choices: tuple[str, ...] | None = None
    range: Range | None = None
    hparam: HParam | None = None


def field(default: Any = dataclasses.MISSING, *, factory: Callable[[], Any] | None = None, role: str = STATIC,
          choices: tuple[str, ...] | None = None, range: Range | None = None,
          hparam: HParam | None = None) -> Any:
    """A config field with its :class:`Spec`: ``role`` (one of :data:`ROLES`), the allowed
    ``choices`` of a string, the ``range`` of a number, and for a traced key its ``hparam``."""
    if role not in ROLES:
        raise ValueError(f"role {role!r} is not one of {', '.join(ROLES)}")
    if (role == TRACED) != (hparam is not None):
        raise ValueError("a traced field (and only one) says how it enters HParams (use traced())")
    meta = {"spec": Spec(role, choices, range, hparam)}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def traced(default: Any, convert: Callable[[Any, Any, int], float] | None = None, *, name: str | None = None,
           range: Range | None = None) -> Any:
    """A traced config field: ``HParams.<name>`` (the field's own name by default) is
    ``convert(value, cfg, action_size)``, or the value itself, as a float32 scalar."""
    return field(default, role=TRACED, range=range, hparam=HParam(name, convert))


def section(cls: type) -> Any:
    """A field holding a nested section, the frozen dataclass ``cls``: its own fields are
    config keys under this field's name (``train.eval.mode``)."""
    return dataclasses.field(default_factory=cls, metadata={"section": cls})


def subsection(f: dataclasses.Field) -> type | None:
    """The dataclass of a nested-section field (:func:`section`), or None for a key."""
    return f.metadata.get("section")


def leaf_fields(cls: type, prefix: str) -> list[tuple[str, dataclasses.Field]]:
    """``[("train.eval.mode", field), ...]``: every key of the section ``cls`` named ``prefix``,
    nested sections walked in place, in field order."""
    out = []
    for f in dataclasses.fields(cls):
        inner = subsection(f)
        out += leaf_fields(inner, f"{prefix}.{f.name}") if inner else [(f"{prefix}.{f.name}", f)]
    return out


def _her_p(k: float, strategy: str) -> float:
    """``HParams.her_p``: the relabel probability of ``k`` hindsight goals per real one (0 without HER)."""
    from rpl_jax.her import relabel_p  # imports jax: only when hparams are built

    return 0.0 if strategy == "none" else relabel_p(k)


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    name: str = field("FetchReach")
    """Registered task name (``envs.names()``)."""
    controller: str | None = field(None)
    """Baseline controller name (``envs.controller_names(name)``); required iff residual."""
    overrides: dict = field(factory=dict)
    """Task config overrides passed to ``envs.make``, e.g. ``{reward_type: dense}``."""
    controller_params: dict = field(factory=dict)
    """Overrides of the controller's tunable parameters, e.g. ``{push_gain: 0.8}``; names
    and ranges are the controller's ``ranges`` (checked before compilation)."""


@dataclasses.dataclass(frozen=True)
class SacConfig:
    alpha_lr: float = traced(3e-4, range=NON_NEGATIVE)
    """Adam learning rate of log(temperature) (traced)."""
    init_alpha: float = traced(0.2, range=NON_NEGATIVE)
    """Initial temperature (A.2: 0.2)."""
    learn_alpha: bool = field(True)
    """Learn the temperature towards ``target_entropy``."""
    target_entropy: float | None = traced(None, lambda v, cfg, action_size: -float(action_size) if v is None else v)
    """Target entropy; null means -action_size (traced)."""
    log_std_min: float = field(-20.0)
    """Lower clip of the actor's log std (A.2)."""
    log_std_max: float = field(2.0)
    """Upper clip of the actor's log std (A.2)."""
    init_log_std: float | None = field(None)
    """Offset added to the actor's log std output, so at initialisation (last layer zero
    in residual mode) the Gaussian's std before the tanh is exp(init_log_std); null means 0
    (std 1) from scratch and log(0.2) in residual mode, a residual exploring about 0.2 of its
    range as DDPG's noise does (docs/residual_recipe.md)."""


@dataclasses.dataclass(frozen=True)
class Td3Config:
    policy_noise: float = traced(0.2, range=NON_NEGATIVE)
    """Std of the target policy smoothing noise."""
    noise_clip: float = traced(0.5, range=NON_NEGATIVE)
    """Clip of the target policy smoothing noise."""
    policy_delay: int = field(2, range=POSITIVE)
    """The actor is updated every policy_delay critic updates."""


@dataclasses.dataclass(frozen=True)
class AlgoConfig:
    name: str = field("ddpg", choices=("ddpg", "td3", "sac"))
    """Learner: ddpg | td3 | sac."""
    hidden: int = field(256, range=POSITIVE)
    """Units per hidden layer (actor and critic)."""
    depth: int = field(3, range=POSITIVE)
    """Hidden layers (A.1: 3 for DDPG, A.2: 2 for SAC)."""
    actor_lr: float = traced(1e-3, range=NON_NEGATIVE)
    """Adam learning rate of the actor (traced)."""
    critic_lr: float = traced(1e-3, range=NON_NEGATIVE)
    """Adam learning rate of the critic(s) (traced)."""
    gamma: float = traced(0.98, range=UNIT)
    """Discount factor (traced)."""
    polyak: float = traced(0.95, range=UNIT)
    """target <- polyak * target + (1 - polyak) * online at each target update (traced)."""
    target_update: str = field("cycle", choices=("cycle", "step"))
    """When targets are averaged: once per 'cycle' (HER baselines, A.1) or every 'step' (TD3:
    every ``algo.td3.policy_delay``-th step, with its actor)."""
    batch_size: int = field(256, range=POSITIVE)
    """Transitions per gradient update; scale with num_envs (:data:`SIZING`)."""
    action_l2: float = traced(1.0, range=NON_NEGATIVE)
    """Coefficient of mean(actor_output^2) in the actor loss (the residual in residual mode)."""
    residual_scale: float | None = traced(None, lambda v, cfg, n: residual_scale(cfg.algo))
    """Residual mode: the env acts ``clip(f(s) + residual_scale * r, -1, 1)`` for the learner's
    action ``r`` in [-1, 1], so the residual can move each action dimension by at most this much
    (traced; in (0, 2]). The learner (actor, critic, exploration noise, the L2 penalty, SAC's
    entropy) works in r's units, as if the env's action were rescaled. null: 0.3 in residual
    mode, the bounded residual of docs/residual_recipe.md (over FetchPickAndPlace's sticky
    controller every actor epoch at 1.0 fell to 0.75 success, none at 0.3); unused from scratch."""
    random_eps: float = traced(0.3, range=UNIT)
    """DDPG/TD3 exploration: probability of a uniform random action."""
    noise_eps: float = traced(0.2, range=NON_NEGATIVE)
    """DDPG/TD3 exploration: std of the Gaussian action noise."""
    td3: Td3Config = section(Td3Config)
    """TD3's target smoothing and actor delay (``algo.td3.*``)."""
    sac: SacConfig = section(SacConfig)
    """SAC's temperature and Gaussian actor (``algo.sac.*``)."""
    obs_clip: float = traced(200.0, range=POSITIVE)
    """Raw observations and goals are clipped to [-obs_clip, obs_clip] before normalising."""
    norm_clip: float = traced(5.0, range=POSITIVE)
    """Normalised inputs are clipped to [-norm_clip, norm_clip]."""
    norm_eps: float = field(0.01, range=POSITIVE)
    """Lower bound of the normaliser's std."""
    residual: bool = field(False)
    """Learn a residual on env.controller (last actor layer zero-initialised)."""
    train_controller: bool = field(False)
    """Residual mode: also learn the controller's tunable parameters through the actor loss
    (rpl_jax.controller_learning); needs a stateless controller with ranges."""
    controller_lr: float = traced(1e-3, range=NON_NEGATIVE)
    """Adam learning rate of the controller parameters when train_controller, a share of each
    parameter's range per step (rpl_jax.controller_params.to_unit; traced)."""


@dataclasses.dataclass(frozen=True)
class EvalConfig:
    mode: str = field("phase", choices=("phase", "ride"))
    """Where the evaluation episodes run. 'phase': after the epoch's cycles, as rollouts of the
    training envs (its own chain of episode_length control steps, scoring the epoch's final
    policy). 'ride': as ``envs`` extra envs of each cycle's collection rollout, acting
    deterministically and never stored; the first cycle's score the policy the epoch STARTED
    with (the previous epoch's result, one epoch late) and add no chained steps, which is what
    a latency-bound GPU epoch pays for (docs/performance.md). Needs ``every`` 1,
    train.devices 1, and neither residual training nor keep_best (they judge the epoch's own
    update). Training is the same as with 'phase': the exploring envs' resets, noise and
    controller draws are those of a rollout of them alone (tests/test_eval_ride.py)."""
    every: int = field(1, role=RUN, range=POSITIVE)
    """Evaluate after every this many epochs and after the last one; the other epochs log
    eval_success / eval_return as NaN and skip the evaluation's env steps (a ``lax.cond``).
    Training does not depend on it: the same seeds give the same parameters whatever it is."""
    envs: int = field(50, range=POSITIVE)
    """Deterministic evaluation episodes at the end of every evaluated epoch (A.1: 50). They
    are the first ``envs`` episodes of ceil(envs / train.num_envs) rollouts of the training
    envs (one rollout program per epoch), so a multiple of train.num_envs wastes none."""


@dataclasses.dataclass(frozen=True)
class HerConfig:
    strategy: str = field("future", choices=("future", "final", "episode", "none"))
    """Where relabelled goals come from: 'future' (a later step of the same episode), 'final'
    (its last step), 'episode' (any of its steps), or 'none' (no relabelling: tasks without goals,
    and rewards HER cannot recompute, the env's ``relabelable`` false)."""
    k: float = traced(4.0, lambda k, cfg, n: _her_p(k, cfg.train.her.strategy), name="her_p", range=NON_NEGATIVE)
    """Relabelled goals per real one; relabel probability 1 - 1/(1+k) (traced)."""


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    num_envs: int = field(2, range=POSITIVE)
    """Training envs stepped in parallel; each cycle collects one full episode per env."""
    eval: EvalConfig = section(EvalConfig)
    """The evaluation: where its episodes run, how often and how many (``train.eval.*``)."""
    epochs: int = field(50, role=RUN, range=POSITIVE)
    """Epochs (one jitted call each)."""
    cycles_per_epoch: int = field(40, range=POSITIVE)
    """Collect-then-update cycles per epoch (A.1: 40)."""
    updates_per_cycle: int = field(50, range=POSITIVE)
    """Gradient updates per cycle (A.1: 50 batches per cycle)."""
    buffer_size: int = field(1_000_000, range=POSITIVE)
    """Replay capacity in transitions (rounded down to whole episodes)."""
    warmup_steps: int = traced(0, range=NON_NEGATIVE)
    """Env steps per run at the start of training whose actions are uniformly random in
    [-1, 1] (the learner's output: the residual in a residual run), with no gradient update
    until they are stored, as SAC's 10,000 random steps in the Residual Policy Learning report's
    appendix A.2. Counted in whole cycles: a cycle that starts before ``warmup_steps`` env
    steps acts at random, and updates begin in the cycle that reaches it. 0: off."""
    her: HerConfig = section(HerConfig)
    """Hindsight experience replay: its goal strategy and relabelling rate (``train.her.*``)."""
    seed: int = field(0, role=SEED)
    """Seed of the first run; run i of --seeds N uses seed + i."""
    checkpoint_every: int = field(10, role=RUN, range=NON_NEGATIVE)
    """Epochs between full-state checkpoints in RUN_DIR/checkpoints (the last epoch is always
    saved too); 0 disables checkpoints."""
    keep_best: bool = field(False, role=RUN)
    """Also export each run's best-evaluated policy so far to RUN_DIR/policy_best/seed_<s>/
    (rpl_jax.best_policy): after every evaluated epoch whose eval_success beats the run's best,
    the end-of-epoch policy, its epoch and score. The score picked it, so it is optimistic:
    judge the policy by `rpl-jax eval RUN_DIR/policy_best`."""
    devices: int | str = field(1, role=PLACEMENT)
    """Devices the run is data-parallel over (rpl_jax.sharding): 1, N (the first N of
    jax.devices(), every host's after jax.distributed.initialize) or 'all'. num_envs,
    eval.envs and algo.batch_size must be divisible by it."""
    replay_shards: int | None = field(None, role=PLACEMENT)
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
SPECS: dict[str, Spec] = {key: f.metadata["spec"]
                          for name, cls in SECTIONS.items() for key, f in leaf_fields(cls, name)}
"""``{"algo.gamma": Spec(role="traced", ...), ...}``: every config key's metadata, in field order."""


def keys(role: str) -> tuple[str, ...]:
    """The config keys of one role (:data:`ROLES`), in field order."""
    return tuple(k for k, spec in SPECS.items() if spec.role == role)


CHOICES = {k: spec.choices for k, spec in SPECS.items() if spec.choices}
"""``{"algo.name": ("ddpg", "td3", "sac"), ...}``: the keys with a fixed set of values."""
TRACED_KEYS = keys(TRACED)
"""Keys that only set traced coefficients (see :func:`hparams`): a sweep vmaps over them."""
RUN_KEYS = keys(RUN)
"""Keys that change neither shapes, coefficients nor the training itself."""
PLACEMENT_KEYS = keys(PLACEMENT)
"""Keys that say how a run is spread over devices. What they change in the state (the replay
shard count) is checked from the resolved layout (rpl_jax.checkpoint), not the static hash,
so a run with pinned replay_shards resumes on another device count."""


def _hparam_name(key: str) -> str:
    """The ``HParams`` field of a traced key: the name its field gives (:func:`traced`), or its own."""
    return SPECS[key].hparam.name or key.rsplit(".", 1)[1]


HPARAM_NAMES = tuple(_hparam_name(k) for k in TRACED_KEYS)
"""The fields of :class:`~rpl_jax.algos.common.HParams` that the traced keys set, one per key; the
others (:data:`~rpl_jax.algos.common.TASK_HPARAMS`) training sets from the task."""

_GATE = "the critic gate replaced the loss-settling burn-in (rpl_jax.critic_gate, docs/residual_recipe.md)"
_GUARD = "residual training judges every actor epoch by its evaluation guard (rpl_jax.critic_gate, docs/residual_recipe.md)"
RETIRED = {
    "algo.burn_in": "residual training always holds its actor until the critic predicts the controller's "
                    "return (rpl_jax.critic_gate, docs/residual_recipe.md)",
    **{f"algo.burn_in_{k}": _GATE for k in ("beta", "min_epochs", "max_epochs", "rule", "monitor")},
    "algo.accept_actor": _GUARD,
    "algo.accept_tol": _GUARD,
    "algo.actor_warmup": "a learning-rate ramp after the burn-in did not soften the drop it was meant for "
                         "(docs/residual_recipe.md)",
    "algo.noise_spread": "the evaluation guard keeps the controller without a per-env noise ladder; DDPG and TD3 "
                         "explore with the same noise in every env (docs/residual_recipe.md)",
    "algo.observe_base": "the evaluation guard keeps a stochastic controller without the actor and critic seeing "
                         "its action (docs/residual_recipe.md)",
    **{f"algo.target_{k}": "every learner clips its TD targets to the task's value range, its reward_bounds / "
                           "(1 - gamma) (rpl_jax.train.value_range)" for k in ("min", "max")},
    "algo.effective_residual": "storing the residual that acted did not remove the drop it was meant for; the buffer "
                               "stores the actor's residual (docs/residual_recipe.md)",
}
"""Removed keys and what replaced them: a config naming one gets this error, not a did-you-mean."""

MOVED = {"train.eval_mode": "train.eval.mode", "train.eval_every": "train.eval.every",
         "train.num_eval_envs": "train.eval.envs", "train.her_strategy": "train.her.strategy",
         "train.her_k": "train.her.k",
         **{f"algo.{k}": f"algo.sac.{k}" for k in ("alpha_lr", "init_alpha", "learn_alpha", "target_entropy",
                                                   "log_std_min", "log_std_max", "init_log_std")},
         **{f"algo.{k}": f"algo.td3.{k}" for k in ("policy_noise", "noise_clip", "policy_delay")}}
"""Keys that moved, and their place now: a config naming one gets this error; a resolved config
(a checkpoint's, an exported policy's) holding one reads as if at its new place (:func:`with_moved_keys`)."""


def nested_copy(raw: dict) -> dict:
    """A copy of the nested mapping ``raw``, every mapping in it copied too."""
    return {k: nested_copy(v) if isinstance(v, dict) else v for k, v in raw.items()}


def _slot(raw: Any, key: str) -> tuple[dict, str] | None:
    """``(mapping, name)``: where inside the nested ``raw`` the dotted ``key`` is, its last name
    in that mapping; None where ``raw`` does not name ``key``."""
    *parents, name = key.split(".")
    node = raw
    for part in parents:
        node = node.get(part) if isinstance(node, dict) else None
    return (node, name) if isinstance(node, dict) and name in node else None


def holds(raw: Any, key: str) -> bool:
    """Whether the nested mapping ``raw`` (a config file's, a saved run's) names the dotted ``key``."""
    return _slot(raw, key) is not None


def with_moved_keys(raw: dict) -> dict:
    """A copy of the nested mapping ``raw`` with each key of :data:`MOVED` that it holds at its
    new place (where that place is not set already)."""
    out = nested_copy(raw)
    for old, new in MOVED.items():
        slot = _slot(out, old)
        if slot is None:
            continue
        moved = slot[0].pop(slot[1])
        *parents, name = new.split(".")
        node = out
        for part in parents:
            if not isinstance(node.get(part), dict):  # absent or null: the section it moved into
                node[part] = {}
            node = node[part]
        node.setdefault(name, moved)
    return out


SWITCHES_OFF = {"algo.noise_spread": 0.0, "algo.observe_base": False, "algo.effective_residual": False}
"""The removed switches and the value that left each off: a resolved config (a checkpoint's, an
exported policy's) holding one at that value trained as one without it does."""

READ_BY_ACTING = ("algo.observe_base",)
"""The removed switches that changed what a policy acts on (the actor's input)."""


def switches_on(raw: dict, keys: tuple[str, ...] = tuple(SWITCHES_OFF)) -> list[str]:
    """``"key: value"`` of each of ``keys`` (removed switches) that the resolved config ``raw``
    sets to something other than off (:data:`SWITCHES_OFF`)."""
    out = []
    for key in keys:
        slot = _slot(raw, key)
        if slot is not None and slot[0][slot[1]] != SWITCHES_OFF[key]:
            out.append(f"{key}: {slot[0][slot[1]]!r}")
    return out


def without_off_switches(raw: dict) -> dict:
    """The resolved config ``raw`` without the removed switches it holds at their off value."""
    out = nested_copy(raw)
    for key, off in SWITCHES_OFF.items():
        slot = _slot(out, key)
        if slot is not None and slot[0][slot[1]] == off:
            del slot[0][slot[1]]
    return out


def upgrade_resolved(raw: dict) -> dict:
    """A resolved config (an exported policy's, a checkpoint's) as this version reads it: the
    removed keys dropped (what they set is gone from training; acting never read them), the
    moved keys at their new place (:data:`MOVED`), and a residual bound that the file does not
    name set to 1.0, the default when it was written. A switch that acting did read
    (:data:`READ_BY_ACTING`), left on, is a ``ValueError``."""
    on = switches_on(raw, READ_BY_ACTING)
    if on:
        raise ValueError(f"{', '.join(on)}: removed: {'; '.join(RETIRED[k.split(':')[0]] for k in on)}; a policy "
                         "trained with it cannot act without it: train it again")
    out = with_moved_keys(raw)
    for key in RETIRED:
        slot = _slot(out, key)
        if slot is not None:
            del slot[0][slot[1]]
    if isinstance(out.get("algo"), dict) and "residual_scale" not in out["algo"]:
        out["algo"]["residual_scale"] = 1.0
    return out


def value_of(cfg: Config, key: str) -> Any:
    """The value of the config key ``key`` (``"train.eval.mode"``) in ``cfg``."""
    out: Any = cfg
    for name in key.split("."):
        out = getattr(out, name)
    return out


def with_value(cfg: Any, key: str, value: Any) -> Any:
    """A copy of ``cfg`` (a :class:`Config` or a section) with the key ``key`` set to ``value``,
    unchecked (validation is :func:`~rpl_jax.config.checks.from_dict`'s)."""
    name, _, rest = key.partition(".")
    return dataclasses.replace(cfg, **{name: with_value(getattr(cfg, name), rest, value) if rest else value})


def flat(cfg: Config) -> dict:
    """``{"algo.hidden": 256, ..., "train.eval.mode": "phase", ...}``: one entry per config key."""
    return {key: value_of(cfg, key) for key in SPECS}


def static_config(cfg: Config) -> dict:
    """The fields of role ``static``, those that fix shapes and the compiled structure (all but
    the traced, run, placement and seed keys): runs that agree on them (and on the placement)
    share one compiled, vmapped epoch."""
    return {k: v for k, v in flat(cfg).items() if SPECS[k].role == STATIC}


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


RESIDUAL_LOG_STD = math.log(0.2)
"""``algo.sac.init_log_std`` when null for a SAC residual (docs/residual_recipe.md)."""


def init_log_std(a: AlgoConfig) -> float:
    """SAC's initial log std in force: ``algo.sac.init_log_std``, or when null
    :data:`RESIDUAL_LOG_STD` for a residual and 0 otherwise."""
    if a.sac.init_log_std is not None:
        return a.sac.init_log_std
    return RESIDUAL_LOG_STD if a.residual and a.name == "sac" else 0.0


def hparams(cfg: Config, action_size: int) -> HParams:
    """The traced coefficients of ``cfg`` as float32 scalars: one per traced key, named and
    converted as its field says (:func:`traced`), and the TD-target clip unbounded until the
    task sets it (:data:`~rpl_jax.algos.common.TASK_HPARAMS`)."""
    import jax.numpy as jnp

    from rpl_jax.algos.common import HParams

    values, out = flat(cfg), {}
    for key in TRACED_KEYS:
        convert = SPECS[key].hparam.convert
        out[_hparam_name(key)] = values[key] if convert is None else convert(values[key], cfg, action_size)
    out.update(target_min=-math.inf, target_max=math.inf)  # the task's, once known (rpl_jax.train.value_range)
    return HParams(**{k: jnp.asarray(v, jnp.float32) for k, v in out.items()})
