"""The training loop: ``make_train(cfg, env) -> Trainer``, one jitted epoch of every run.

An epoch is one jitted call: a ``lax.scan`` over phases (:class:`Phases`), each one rollout.
A training phase (a cycle) collects one full episode per env (``num_envs x T`` steps, see
:mod:`rpl_jax.rollout`), inserts it in the buffer, updates the normaliser, then runs
``updates_per_cycle`` gradient updates (an inner ``lax.scan``); the evaluation is more
phases of the same scan (or envs riding along the cycles' rollouts), so the physics is traced
and compiled once per epoch. The critic gate and guard close the epoch. Nothing inside an
epoch returns to the host; per-epoch scalar metrics do.

NaN safety: diverged envs are reset by :class:`~envs.env.VecEnv` and their transitions
masked out of the buffer (``nan_resets`` counts them); an update whose loss is not finite is
skipped, leaving parameters and optimiser states unchanged (``skipped_updates`` counts them).
Both are per-epoch sums; the other metrics are means.

The config is resolved once, in :func:`make_setup`, into the static :class:`Setup` (specs
:class:`Loop`, :class:`ResidualFeatures` and :class:`Phases`, the env, learner, replay and
device layout); the functions below are module-level and pure in ``(setup, state, key)``,
and ``TrainState.hp`` holds the traced coefficients. Runs (seeds, sweep points) are a leading
axis of the state (:class:`Trainer`). Several devices (``train.devices``): the same
functions, placed and constrained by ``Setup.placement`` (:mod:`rpl_jax.sharding`); the
replay is then :mod:`rpl_jax.sharded_buffer`'s.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
from flax import struct

from envs.controller import Controller
from envs.env import Env, VecEnv, vmap_runs
from rpl_jax import controller_learning, critic_gate, her, sharding
from rpl_jax.algos import Algo, AlgoState, Batch, HParams, make_algo
from rpl_jax.algos.common import actor_gate, update_targets
from rpl_jax.buffer import BufferState, EpisodeBuffer, tree_nbytes
from rpl_jax.config import Config, hparams, init_log_std, trainable_controller_errors
from rpl_jax.controller_params import with_params
from rpl_jax.normalizer import update_stats
from rpl_jax.policy import ResidualPolicy, initial_norm, input_size, observation_input
from rpl_jax.rollout import episode_stats, eval_values, rollout
from rpl_jax.sharded_buffer import ShardedBuffer, draw_batch, make_sharded_buffer
from rpl_jax.sharding import Placement

# fold_in data of the warm-up's uniform draws (train.warmup_steps), apart from the step key's splits.
WARMUP_STREAM = 0x57A2


@struct.dataclass
class TrainState:
    """Everything that changes during training (one seed; vmapped runs add a leading axis).

    Attributes:
      algo: learner parameters, targets, optimiser states.
      norm: normaliser statistics: ``{"observation", "goal"}`` (goal tasks) or ``{"obs"}``.
      buffer: replay buffer.
      gate: the residual actor's gate and guard (:class:`rpl_jax.critic_gate.Gate`).
      hp: traced coefficients.
      key: PRNG key.
      epoch: int32, epochs completed.
    """

    algo: AlgoState
    norm: dict
    buffer: BufferState
    gate: critic_gate.Gate
    hp: HParams
    key: jax.Array
    epoch: jax.Array


@dataclasses.dataclass(frozen=True)
class Loop:
    """The loop's sizes and schedule, resolved once from the config (static)."""

    num_envs: int
    num_eval_envs: int
    cycles_per_epoch: int
    updates_per_cycle: int
    epochs: int
    eval_every: int
    batch_size: int
    her_strategy: str
    target_update: str
    norm_eps: float

    @property
    def eval_chunks(self) -> int:
        """Rollouts of the ``num_envs`` training envs that hold the ``num_eval_envs``
        evaluation episodes (``train.eval.mode: phase``)."""
        return -(-self.num_eval_envs // self.num_envs)

    @classmethod
    def of(cls, cfg: Config) -> "Loop":
        t, a = cfg.train, cfg.algo
        return cls(num_envs=t.num_envs, num_eval_envs=t.eval.envs, cycles_per_epoch=t.cycles_per_epoch,
                   updates_per_cycle=t.updates_per_cycle, epochs=t.epochs, eval_every=t.eval.every,
                   batch_size=a.batch_size, her_strategy=t.her.strategy, target_update=a.target_update,
                   norm_eps=a.norm_eps)


@dataclasses.dataclass(frozen=True)
class ResidualFeatures:
    """What a residual run learns besides the residual (static; false from scratch):
    ``algo.train_controller``."""

    train_controller: bool = False

    @classmethod
    def of(cls, cfg: Config) -> "ResidualFeatures":
        return cls(train_controller=cfg.algo.train_controller)


@dataclasses.dataclass(frozen=True)
class Phases:
    """How an epoch's ``lax.scan`` lays out its phases, each one rollout of ``venv``.

    ``train.eval.mode: phase``: ``venv`` is the ``num_envs`` training envs, rolled out by
    ``cycles_per_epoch`` training phases and then ``eval_phases`` evaluation phases (acting
    deterministically, storing nothing). ``ride``: ``venv`` holds ``num_envs + num_eval_envs``
    envs and there are no evaluation phases; in every phase the first ``explore_rows`` envs
    explore and make the cycle's episodes and the rest act deterministically, never stored;
    the first phase's riding episodes are the epoch's evaluation (the policy the epoch
    started with)."""

    venv: VecEnv
    eval_phases: int
    explore_rows: int | None = None

    @property
    def riding(self) -> bool:
        return self.explore_rows is not None


@dataclasses.dataclass(frozen=True)
class Setup:
    """Static part of a run, closed over by the jitted functions (never traced)."""

    loop: Loop
    residual: ResidualFeatures
    env: Env
    controller: Controller | None
    venv: VecEnv
    algo: Algo
    buffer: EpisodeBuffer | ShardedBuffer
    goal: bool
    obs_shapes: Any
    x_dim: int
    placement: Placement
    phases: Phases

    @property
    def steps_per_epoch(self) -> int:
        return self.loop.cycles_per_epoch * self.venv.num_envs * self.venv.episode_length

    @property
    def updates_per_epoch(self) -> int:
        return self.loop.cycles_per_epoch * self.loop.updates_per_cycle


def task_errors(cfg: Config, env: Env, controller: Controller | None) -> list[str]:
    """What the config asks of this task and controller (HER, episodes of T in the replay,
    the controller given here): the config alone was checked by :mod:`rpl_jax.config`."""
    a, t = cfg.algo, cfg.train
    T = env.episode_length
    capacity = t.buffer_size // T
    errors = []
    if a.residual and controller is None:
        errors.append("algo.residual is true but no controller was given")
    if controller is not None and not a.residual:
        errors.append(f"controller {controller.name!r} given but algo.residual is false")
    if not env.goal_conditioned and t.her.strategy != "none":
        errors.append(f"train.her.strategy={t.her.strategy!r} needs a goal-conditioned task; use 'none'")
    elif t.her.strategy != "none" and not env.unwrapped.relabelable:
        errors.append(f"train.her.strategy={t.her.strategy!r}: this task's reward depends on the episode's "
                      "history (e.g. a success bonus paid once) or its episodes end at the goal's success "
                      "(HER would keep that termination for the new goal), so HER cannot relabel it; use 'none'")
    if capacity >= 2**31:
        errors.append(f"train.buffer_size={t.buffer_size} holds {capacity} episodes of T={T}; the replay indexes "
                      f"episodes with int32, so at most {2**31 - 1} ({(2**31 - 1) * T} transitions)")
    if capacity < t.num_envs:
        errors.append(
            f"train.buffer_size={t.buffer_size} holds {capacity} episodes of T={T}, fewer than "
            f"train.num_envs={t.num_envs} (one insert)"
        )
    return errors + trainable_controller_errors(a, controller)


def layout_errors(cfg: Config, T: int, devices: int, shards: int) -> list[str]:
    """What the config asks of the visible devices and of each replay shard."""
    t = cfg.train
    capacity = t.buffer_size // T
    errors = sharding.layout_errors(cfg, devices, shards)
    if not errors and shards > 1 and capacity // shards < t.num_envs // shards:
        errors.append(f"train.buffer_size={t.buffer_size} holds {capacity // shards} episodes of T={T} per replay "
                      f"shard, fewer than the {t.num_envs // shards} envs feeding each of the {shards} shards")
    return errors


def make_setup(cfg: Config, env: Env, controller: Controller | None = None) -> Setup:
    """Checks ``cfg`` against the task and the devices (one ``ValueError`` naming every
    error) and builds the static pieces (nothing compiled)."""
    a, t = cfg.algo, cfg.train
    T = env.episode_length
    devices = sharding.device_count(t.devices)
    shards = t.replay_shards or devices
    errors = task_errors(cfg, env, controller)
    errors += layout_errors(cfg, T, devices, shards)
    if errors:
        raise ValueError(f"{len(errors)} config error(s):\n  " + "\n  ".join(errors))
    if controller is not None and cfg.env.controller_params:
        controller = with_params(controller, cfg.env.controller_params)
    goal = bool(env.goal_conditioned)
    obs_shapes = jax.eval_shape(env.reset, jax.random.key(0)).obs
    x_dim = input_size(obs_shapes, goal)
    placement = sharding.make_placement(devices, shards)
    venv = placement.vec_env(env, t.num_envs)
    loop = Loop.of(cfg)
    if t.eval.mode == "ride":
        phases = Phases(placement.vec_env(env, t.num_envs + t.eval.envs), 0, explore_rows=t.num_envs)
    else:
        phases = Phases(venv, loop.eval_chunks)
    buffer = make_sharded_buffer(t.buffer_size // T, T, t.num_envs, shards)
    return Setup(loop=loop, residual=ResidualFeatures.of(cfg), env=env, controller=controller, venv=venv,
                 algo=make_algo(a, env.action_size, init_log_std(a)), buffer=buffer, goal=goal, obs_shapes=obs_shapes,
                 x_dim=int(x_dim), placement=placement, phases=phases)


def example_step(setup: Setup) -> Any:
    """Shapes of one stored step of one env (what :func:`rpl_jax.rollout.rollout` emits)."""
    f32 = lambda *s: jax.ShapeDtypeStruct(s, jnp.float32)  # noqa: E731
    obs = setup.obs_shapes
    next_obs = {"observation": obs["observation"], "achieved_goal": obs["achieved_goal"]} if setup.goal else obs
    return {"obs": obs, "action": f32(setup.env.action_size), "reward": f32(), "terminated": f32(), "next_obs": next_obs}


def init_norm(setup: Setup) -> dict:
    """Empty normaliser statistics of the task's observations (:func:`rpl_jax.policy.initial_norm`)."""
    return initial_norm(setup.obs_shapes, setup.goal)


def policy_input(setup: Setup, norm: dict, hp: HParams, obs: Any) -> jax.Array:
    """Clipped, normalised ``[observation, desired_goal]`` (or flat obs): ``[B, x_dim]``
    (:func:`rpl_jax.policy.observation_input`)."""
    return observation_input(norm, hp, setup.loop.norm_eps, obs)


def update_norm(setup: Setup, norm: dict, hp: HParams, traj: dict) -> dict:
    """Adds the valid steps of a rollout; goal statistics see desired AND achieved goals
    (hindsight goals are achieved goals)."""
    clip = lambda x: jnp.clip(x, -hp.obs_clip, hp.obs_clip)  # noqa: E731
    step, valid = traj["step"], traj["valid"]
    if not setup.goal:
        return {"obs": update_stats(norm["obs"], clip(step["obs"]), valid)}
    # On several devices the goals are joined along time, where joining along the split env
    # axis would gather them on every device; one device keeps the historical (bitwise) order.
    axis = 0 if setup.placement.mesh is None else 1
    goals = jnp.concatenate([step["obs"]["desired_goal"], step["next_obs"]["achieved_goal"]], axis=axis)
    return {
        "observation": update_stats(norm["observation"], clip(step["obs"]["observation"]), valid),
        "goal": update_stats(norm["goal"], clip(goals), jnp.concatenate([valid, valid], axis=axis)),
    }


def make_policy(setup: Setup, ts: TrainState, deterministic: bool | jax.Array,
                explore_rows: int | None = None, random: jax.Array | None = None) -> Callable:
    """The batched env policy of the current parameters, ``policy(obs, cstate, key) -> (action,
    residual, cstate)``: :meth:`rpl_jax.policy.ResidualPolicy.act_envs` of the training state's
    policy, with the collection's exploration.

    ``deterministic``: a Python bool, or a traced bool scalar: then both residuals are computed
    from one actor forward (:func:`rpl_jax.algos.common.split_act`) and selected, so one traced
    rollout serves exploring and evaluating. The key use is the same either way (a deterministic residual ignores its key).
    ``explore_rows`` (``train.eval.mode: ride``; ``deterministic`` is then ignored): the first
    ``explore_rows`` envs explore, with the noise of a batch of exactly that many envs (so the
    same key gives them the same noise as a rollout of those envs alone), and the rest act
    deterministically. ``random`` (a traced bool scalar,
    ``train.warmup_steps``): where true, the exploring rows' residual is uniform in [-1, 1]
    instead, drawn from a key folded out of the step's (so the other draws stay as they are)."""

    def act_fn(state, x, key, hp, det):
        if explore_rows is not None:  # one actor forward over all rows (Algo.act_rows)
            out = setup.algo.act_rows(state, x, key, hp, explore_rows)
        else:
            out = setup.algo.act(state, x, key, hp, det)  # a traced bool: one forward too
        if random is None:
            return out
        uniform = jax.random.uniform(jax.random.fold_in(key, WARMUP_STREAM), out.shape, out.dtype, -1.0, 1.0)
        rows = out.shape[0] if explore_rows is None else explore_rows
        return jnp.where(random & (jnp.arange(out.shape[0]) < rows)[:, None], uniform, out)

    policy = ResidualPolicy(controller=controller_learning.bound_controller(setup.controller, ts.algo),
                            act_fn=act_fn, actor=ts.algo.actor, norm=ts.norm, hp=ts.hp,
                            norm_eps=setup.loop.norm_eps)
    return lambda obs, cstate, key: policy.act_envs(obs, cstate, key, deterministic)


def init_train_state(setup: Setup, key: jax.Array, hp: HParams) -> TrainState:
    k_algo, k_run = jax.random.split(key)
    algo = setup.algo.init(k_algo, setup.x_dim, hp)
    if setup.residual.train_controller:
        algo = algo.replace(controller=controller_learning.init(setup.controller))
    return TrainState(
        algo=algo,
        norm=init_norm(setup),
        buffer=setup.buffer.init(example_step(setup)),
        gate=critic_gate.init_gate(setup.controller is not None, algo),
        hp=hp,
        key=k_run,
        epoch=jnp.zeros((), jnp.int32),
    )


def insert_episodes(setup: Setup, ts: TrainState, traj: dict) -> tuple[TrainState, dict]:
    """A training rollout's episodes into the buffer and the normaliser; its metrics."""
    stats = episode_stats(traj)
    ts = ts.replace(
        buffer=setup.placement.constrain(setup.buffer.insert(ts.buffer, traj["step"], stats["length"])),
        norm=update_norm(setup, ts.norm, ts.hp, traj),
    )
    metrics = {"train_success": stats["success"], "train_return": stats["return"]}
    return ts, dict(metrics, nan_resets=jnp.sum(traj["diverged"]))


def sample_transitions(setup: Setup, ts: TrainState, key: jax.Array) -> dict:
    """``batch_size`` raw stored steps (leaves ``[B, ...]``), HER-relabelled for goal tasks
    (each replay shard gives its share, see :mod:`rpl_jax.sharded_buffer`)."""
    strategy = setup.loop.her_strategy

    def draw(ring: EpisodeBuffer, state: BufferState, k: jax.Array, n: int) -> dict:
        if setup.goal and strategy != "none":
            return her.sample(ring, state, k, n, strategy=strategy, p=ts.hp.her_p,
                              compute_reward=setup.env.compute_reward,
                              goal_free=setup.env.unwrapped.goal_free_reward)[0]
        return ring.sample(state, k, n)

    return setup.placement.constrain(draw_batch(setup.buffer, ts.buffer, key, setup.loop.batch_size, draw))


def to_batch(setup: Setup, ts: TrainState, tr: dict) -> Batch:
    """The learner's update :class:`Batch` of raw transitions ``tr`` (normalised inputs)."""
    if setup.goal:
        next_obs = dict(tr["next_obs"], desired_goal=tr["obs"]["desired_goal"])
    else:
        next_obs = tr["next_obs"]
    return Batch(
        x=policy_input(setup, ts.norm, ts.hp, tr["obs"]),
        action=tr["action"],
        reward=tr["reward"],
        terminated=tr["terminated"],
        next_x=policy_input(setup, ts.norm, ts.hp, next_obs),
    )


# Per-epoch metrics summed over the epoch (the others are averaged).
COUNTS = ("nan_resets", "skipped_updates")
# A cycle's metrics of its collection (:func:`insert_episodes`); the rest of a cycle's
# non-count metrics are its updates' (:func:`learn`).
COLLECTED = ("train_success", "train_return")


def update_keys(key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """An update's ``(batch, learner)`` keys from its key."""
    k_batch, k_update = jax.random.split(key)
    return k_batch, k_update


def update(setup: Setup, ts: TrainState, key: jax.Array) -> tuple[AlgoState, dict]:
    """One gradient step of the learner on a fresh batch drawn with ``key``; skipped (state
    unchanged, ``skipped_updates`` = 1) when a loss or another update metric is not finite,
    or while a replay ring (a shard of a sharded replay) holds no episode: every episode of a
    collection can diverge at its first step, and a draw from an empty ring reads zeros whose
    recomputed reward is a success."""
    k_batch, k_update = update_keys(key)
    return update_on(setup, ts, sample_transitions(setup, ts, k_batch), k_update, replay_ready(ts))


def replay_ready(ts: TrainState) -> jax.Array:
    """Whether every replay ring (each shard of a sharded replay) holds an episode."""
    return jnp.all(ts.buffer.size > 0)


def update_on(setup: Setup, ts: TrainState, tr: dict, k_update: jax.Array,
              ready: jax.Array) -> tuple[AlgoState, dict]:
    """:func:`update` on the raw transitions ``tr`` drawn already, with its learner key
    (:func:`update_keys`) and :func:`replay_ready` of ``ts``; :func:`updates` draws a chunk of
    batches at once and checks the replay once a cycle (on a sharded replay, one all-reduce)."""
    batch = to_batch(setup, ts, tr)
    algo, metrics = setup.algo.update(ts.algo, batch, k_update, value_range(setup, ts.hp), ts.gate.actor_on)
    if setup.residual.train_controller:
        on = actor_gate(ts.gate.actor_on, ts.algo.step, setup.algo.policy_delay)  # with the actor (TD3's delay)
        algo, c_metrics = controller_learning.update(setup.controller, setup.algo, algo, batch.x, tr["obs"], ts.hp, on)
        metrics = dict(metrics, **c_metrics)
    if setup.loop.target_update == "step":
        # With a delayed actor (TD3) the targets move with it, every policy_delay-th step
        # (Fujimoto et al. 2018), also while the critic gate holds the actor still.
        moved = update_targets(algo, critic_gate.target_coef(ts.hp.polyak, ts.gate.actor_on))
        due = actor_gate(jnp.bool_(True), ts.algo.step, setup.algo.policy_delay)
        algo = jax.tree_util.tree_map(lambda new, old: jnp.where(due, new, old), moved, algo)
    ok = jnp.all(jnp.stack([jnp.isfinite(v) for v in metrics.values()])) & ready
    algo = jax.tree_util.tree_map(lambda new, old: jnp.where(ok, new, old), algo, ts.algo)
    return algo, dict(metrics, skipped_updates=(~ok).astype(jnp.float32))


# Bytes of raw transitions one run draws ahead of its updates (see :func:`sample_chunk`).
SAMPLE_CHUNK_BYTES = 16 * 2**20


def sample_chunk(setup: Setup) -> int:
    """Updates whose batches :func:`updates` draws at once: the largest divisor of
    ``train.updates_per_cycle`` whose batches of raw transitions fit in
    :data:`SAMPLE_CHUNK_BYTES` (at least 1)."""
    per_update = setup.loop.batch_size * tree_nbytes(example_step(setup))
    n = setup.loop.updates_per_cycle
    fit = max(1, SAMPLE_CHUNK_BYTES // max(per_update, 1))
    return max(c for c in range(1, min(n, fit) + 1) if n % c == 0)


def updates(setup: Setup, ts: TrainState, key: jax.Array, learning: jax.Array | bool = True) -> tuple[AlgoState, dict]:
    """One cycle's ``updates_per_cycle`` gradient updates (a ``lax.scan``); metrics ``[U]``.
    Where ``learning`` is false (:func:`warmup_phase`), every update is skipped.

    The buffer, normaliser and HER probability do not change during the cycle, so the updates'
    batches are drawn :func:`sample_chunk` at a time, one vmapped draw per chunk, each with its
    update's own batch key: the same transitions as drawing them one by one, in a few wide
    gathers instead of several small ones per update (on a GPU, a chain of small kernels)."""
    n = setup.loop.updates_per_cycle
    chunk = sample_chunk(setup)
    keys = jax.random.split(key, n).reshape((n // chunk, chunk) + key.shape)
    ready = replay_ready(ts) & learning  # the buffer does not change during the cycle

    def body(algo, drawn):
        tr, k_update = drawn
        return update_on(setup, ts.replace(algo=algo), tr, k_update, ready)

    def chunk_body(algo, ks):
        k_batch, k_update = jax.vmap(update_keys)(ks)
        trs = jax.vmap(lambda k: sample_transitions(setup, ts, k))(k_batch)
        return jax.lax.scan(body, algo, (trs, k_update))

    algo, metrics = jax.lax.scan(chunk_body, ts.algo, keys)
    return algo, jax.tree_util.tree_map(lambda m: m.reshape((n,) + m.shape[2:]), metrics)


def cycle_after_rollout(setup: Setup, ts: TrainState, traj: dict, key: jax.Array,
                        learning: jax.Array | bool = True) -> tuple[TrainState, dict]:
    """The rest of a cycle once its exploring rollout ``traj`` is done: insert, then
    :func:`learn` with ``key`` (its updates skipped where ``learning`` is false)."""
    ts, collect_metrics = insert_episodes(setup, ts, traj)
    ts, metrics = learn(setup, ts, key, learning)
    return ts, {**collect_metrics, **metrics}


def value_range(setup: Setup, hp: HParams) -> HParams:
    """``hp`` with its TD-target clip set to the values the task's rewards allow
    (``Env.reward_bounds``): ``[low / (1 - gamma), high / (1 - gamma)]``, a bound of 0 staying 0
    and an unbounded side unclipped."""
    low, high = setup.env.unwrapped.reward_bounds
    if math.isinf(low) and math.isinf(high):
        return hp
    horizon = jnp.where(hp.gamma < 1.0, 1.0 / (1.0 - hp.gamma), jnp.inf)
    value = lambda bound: bound if bound == 0.0 or math.isinf(bound) else bound * horizon  # noqa: E731
    return hp.replace(target_min=jnp.asarray(value(low), jnp.float32), target_max=jnp.asarray(value(high), jnp.float32))


def learn(setup: Setup, ts: TrainState, key: jax.Array, learning: jax.Array | bool = True) -> tuple[TrainState, dict]:
    """A cycle's updates (inner scan) and (per-cycle) targets; the means of the applied
    updates' metrics (NaN when every update of the cycle was skipped) and the count of
    skipped ones."""
    algo, update_metrics = updates(setup, ts, key, learning)
    if setup.loop.target_update == "cycle":
        algo = update_targets(algo, critic_gate.target_coef(ts.hp.polyak, ts.gate.actor_on))
    skipped = update_metrics.pop("skipped_updates")
    applied = jnp.sum(1.0 - skipped)
    # Means over the updates that were applied (a skipped update's metrics are not finite).
    metrics = {k: jnp.where(applied > 0, jnp.sum(jnp.where(skipped > 0, 0.0, v)) / jnp.maximum(applied, 1.0),
                            jnp.nan) for k, v in update_metrics.items()}
    return ts.replace(algo=algo), {**metrics, "skipped_updates": jnp.sum(skipped)}


def critic_values(setup: Setup, ts: TrainState, traj: dict) -> dict:
    """Per env ``[N]`` of a deterministic rollout ``traj``: the critic's prediction at the
    episode's read steps and the bootstrapped returns to go it saw there
    (:func:`rpl_jax.critic_gate.episode_values`)."""
    step, valid = traj["step"], traj["valid"]
    n, t = valid.shape
    flat = lambda x: jnp.reshape(x, (n * t,) + x.shape[2:])  # noqa: E731
    obs = jax.tree_util.tree_map(flat, step["obs"])
    x = policy_input(setup, ts.norm, ts.hp, obs)
    q = jnp.min(setup.algo.q(ts.algo, x, flat(step["action"])), axis=0).reshape(n, t)
    return critic_gate.episode_values(q, step["reward"], valid, ts.hp.gamma)


def evaluated_values(setup: Setup, ts: TrainState, traj: dict) -> dict:
    """What an evaluation reports per env of its deterministic rollout ``traj``: the episode
    values (:func:`rpl_jax.rollout.eval_values`) and the critic's (:func:`critic_values`)."""
    return {**eval_values(traj), **critic_values(setup, ts, traj)}


def eval_keys(setup: Setup, key: jax.Array) -> jax.Array:
    """The evaluation rollouts' keys ``[eval_chunks]``: ``key`` itself when one rollout holds
    them all (so its first ``num_eval_envs`` episodes are those of ``evaluate`` on
    ``num_eval_envs`` envs with ``key``: a key split over N envs starts with its split over n,
    under ``jax_threefry_partitionable``, JAX's default; with it off the episodes are other
    draws from the same distribution)."""
    chunks = setup.loop.eval_chunks
    return key[None] if chunks == 1 else jax.random.split(key, chunks)


def eval_due(setup: Setup, epoch: jax.Array) -> jax.Array | bool:
    """Whether ``train.eval.every`` evaluates after epoch ``epoch`` (always after the last)."""
    loop = setup.loop
    if loop.eval_every == 1:
        return True
    return ((epoch + 1) % loop.eval_every == 0) | (epoch + 1 >= loop.epochs)


def eval_metrics(setup: Setup, values: dict) -> dict:
    """``eval_success``, ``eval_return`` and ``eval_final_<metric>`` (the env's metrics at the
    episodes' last steps): means over the first ``num_eval_envs`` episodes of the evaluation
    rollouts' per-env ``values`` (leaves ``[eval_chunks, num_envs]``)."""
    n = setup.loop.num_eval_envs

    def mean(v):
        if setup.placement.mesh is None:
            return jnp.mean(jnp.reshape(v, (-1,))[:n])
        # Split env axis: a mask keeps the sum on each device (one all-reduce, no reshard).
        first = jnp.arange(v.size).reshape(v.shape) < n
        return jnp.sum(jnp.where(first, v, 0.0)) / n

    return {"eval_" + k: mean(v) for k, v in values.items()}


def nans(tree: Any) -> Any:
    """NaN-filled arrays of ``tree``'s shapes and dtypes (arrays or shape structs)."""
    return jax.tree_util.tree_map(lambda s: jnp.full(s.shape, jnp.nan, s.dtype), tree)


def epoch_keys(setup: Setup, ts: TrainState) -> tuple[TrainState, jax.Array, jax.Array, jax.Array]:
    """An epoch's keys from ``ts.key``: the state holding the next epoch's key, the cycles'
    collect and update keys ``[C]`` (per cycle, the ``split`` of the cycle's key, as
    ``rpl_jax.testing.reference.cycle`` splits it) and the evaluation's key."""
    key, k_cycles, k_eval = jax.random.split(ts.key, 3)
    pairs = jax.vmap(jax.random.split)(jax.random.split(k_cycles, setup.loop.cycles_per_epoch))
    return ts.replace(key=key), pairs[:, 0], pairs[:, 1], k_eval


def train_epoch(setup: Setup, ts: TrainState, epoch: jax.Array | None = None) -> tuple[TrainState, dict]:
    """One epoch (pure; jit / vmap it). Returns the new state and scalar metrics.

    One ``lax.scan`` over the phases of ``setup.phases`` (:class:`Phases`), each one rollout,
    so the physics is traced and compiled once. A training phase explores, inserts its
    episodes and runs the cycle's updates (:func:`cycle_after_rollout`); an evaluation phase
    acts deterministically, stores nothing and updates nothing, and its per-env success and
    return make the evaluation metrics (``rpl_jax.testing.reference.evaluation`` computes the
    same alone). The phase index is unbatched, so the ``lax.cond`` between the two stays a
    conditional under a vmap over runs. ``epoch``: the epoch ``train.eval.every`` decides on
    (default ``ts.epoch``); pass it unbatched when ``ts`` is one run inside a vmap."""
    C = setup.loop.cycles_per_epoch
    ts, k_collect, k_updates, k_eval = epoch_keys(setup, ts)
    k_eval_rollouts = eval_keys(setup, k_eval)[:setup.phases.eval_phases]
    rollout_keys = jnp.concatenate([k_collect, k_eval_rollouts])
    cycle_keys = jnp.concatenate([k_updates, k_eval_rollouts])  # unused by evaluation phases
    phase = _phase_fn(setup, C, eval_due(setup, ts.epoch if epoch is None else epoch))
    ts, out = jax.lax.scan(phase, ts, (jnp.arange(rollout_keys.shape[0]), rollout_keys, cycle_keys))
    evals = slice(0, 1) if setup.phases.riding else slice(C, None)
    return close_epoch(setup, ts, out["train"], jax.tree_util.tree_map(lambda v: v[evals], out["eval"]))


def warmup_phase(setup: Setup, ts: TrainState, i: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``train.warmup_steps`` at cycle ``i`` of the epoch: ``(random, learning)``, whether the
    cycle acts uniformly at random (it starts before ``warmup_steps`` env steps per run were
    collected) and whether its updates run (it ends with at least that many)."""
    per_cycle = setup.steps_per_epoch // setup.loop.cycles_per_epoch
    cycle = (ts.epoch * setup.loop.cycles_per_epoch + i).astype(jnp.float32)
    warm_cycles = jnp.ceil(ts.hp.warmup_steps / per_cycle)
    return cycle < warm_cycles, cycle + 1 >= warm_cycles


def _phase_fn(setup: Setup, C: int, due: jax.Array | bool) -> Callable:
    """The scan body of :func:`train_epoch`: phase ``i`` with its rollout key and its cycle's
    update key; outputs ``{"train": metrics, "eval": per-env values}``, NaN where the phase
    has none."""
    explore_rows = setup.phases.explore_rows
    # Shapes of a branch's outputs, recorded while lax.cond traces the branch that has them
    # (its first branch), so the other branch's NaN placeholders need no second trace of the
    # updates or the physics; eval_shape stands in if the order ever differs.
    shapes = {}

    def record(name, tree):
        shapes[name] = jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), tree)
        return tree

    def riding(ts, traj, k, learning):
        rows = lambda lo, hi: jax.tree_util.tree_map(lambda x: x[lo:hi], traj)  # noqa: E731
        ts, metrics = cycle_after_rollout(setup, ts, rows(0, explore_rows), k, learning)
        return ts, {"train": metrics, "eval": evaluated_values(setup, ts, rows(explore_rows, None))}

    def training(ts, traj, k, learning):
        values = jax.eval_shape(lambda s: evaluated_values(setup, s, traj), ts)  # computed only when evaluating
        ts, metrics = cycle_after_rollout(setup, ts, traj, k, learning)
        return ts, {"train": record("train", metrics), "eval": nans(values)}

    def evaluating(ts, traj, k, learning):
        train = shapes.get("train") or jax.eval_shape(lambda *a: cycle_after_rollout(setup, *a), ts, traj, k)[1]
        return ts, {"train": nans(train), "eval": evaluated_values(setup, ts, traj)}

    def phase(ts, xs):
        i, k_rollout, k = xs
        is_eval = i >= C

        def active(ts):
            random, learning = warmup_phase(setup, ts, i)
            policy = make_policy(setup, ts, is_eval, explore_rows=explore_rows, random=random & ~is_eval)
            traj = rollout(setup.phases.venv, policy, setup.controller, k_rollout, setup.goal)
            if setup.phases.riding:
                return riding(ts, traj, k, learning)
            return record("active", jax.lax.cond(~is_eval, training, evaluating, ts, traj, k, learning))

        if due is True:
            return active(ts)

        def skipped(ts):  # an evaluation phase of an epoch that train.eval.every skips: no rollout
            return ts, nans((shapes["active"] if "active" in shapes else jax.eval_shape(active, ts))[1])

        return jax.lax.cond(~is_eval | due, active, skipped, ts)

    return phase


def close_epoch(setup: Setup, ts: TrainState, train_out: dict, eval_out: dict) -> tuple[TrainState, dict]:
    """The end of an epoch: the cycles' metrics (``train_out``, leaves ``[C]``) and the
    evaluation's (``eval_out``, per-env leaves ``[chunks, n]``), then the critic gate and guard
    (:mod:`rpl_jax.critic_gate`); the epoch counter advances. An update metric is the mean over
    the cycles that applied an update, NaN when none did."""
    C = setup.loop.cycles_per_epoch
    live = train_out["skipped_updates"][:C] < setup.loop.updates_per_cycle  # cycles that applied one

    def over_cycles(k, v):
        if k in COUNTS:
            return jnp.sum(v[:C])
        if k in COLLECTED:
            return jnp.mean(v[:C])
        return jnp.sum(jnp.where(live, v[:C], 0.0)) / jnp.sum(live)  # 0 / 0: NaN

    metrics = {k: over_cycles(k, v) for k, v in train_out.items()}
    metrics.update(eval_metrics(setup, eval_out))
    gap = critic_gate.gap(metrics)
    gate, algo, gate_metrics = critic_gate.gate_step(ts.gate, ts.algo, gap, metrics["eval_success"],
                                                   metrics["eval_return"], ts.epoch,
                                                   guarded=setup.controller is not None)
    metrics.update(gate_metrics)
    metrics.update(
        epoch=ts.epoch,
        env_steps=(ts.epoch + 1).astype(jnp.float32) * setup.steps_per_epoch,
        actor_on=ts.gate.actor_on.astype(jnp.float32),
        actor_start_epoch=gate.start_epoch,
        critic_gap=gap,
        buffer_episodes=jnp.sum(ts.buffer.size),
    )
    return ts.replace(algo=algo, gate=gate, epoch=ts.epoch + 1), metrics


def train_runs_epoch(setup: Setup, ts: TrainState) -> tuple[TrainState, dict]:
    """:func:`train_epoch` vmapped over the leading run axis of ``ts``. Every run of a call is
    at the same epoch: one unbatched index keeps the ``eval_every`` cond a cond."""
    epoch = ts.epoch[0]
    return vmap_runs(lambda s: train_epoch(setup, s, epoch))(ts)


class Trainer(NamedTuple):
    """What :func:`make_train` returns: one ``init`` / ``epoch`` pair over a leading run axis
    (one run is R = 1).

    Attributes:
      init: ``init(seeds [R] int, hp=None) -> TrainState`` with a leading run axis (jitted);
        run ``r`` is seeded with ``seeds[r]``. ``hp``: the config's coefficients (None), one
        :class:`HParams` shared by every run, or one whose leaves have the leading run axis
        too (a sweep: one run per (seed, coefficients) pair).
      epoch: ``epoch(ts) -> (ts, metrics)``: one epoch of every run (jitted, ``ts`` donated;
        metrics ``[R]``); the pure function is :func:`train_runs_epoch`.
      setup: the static :class:`Setup`.
      hp: the config's traced coefficients (:class:`HParams`, unbatched).
      buffer_nbytes: replay storage bytes of ONE run.
      place: ``place(ts, runs=True) -> ts`` on the run's devices, laid out as the jitted
        functions want it (e.g. a state restored from a checkpoint); ``runs``: whether ``ts``
        has the leading run axis. The identity on one device.
    """

    init: Callable
    epoch: Callable
    setup: Setup
    hp: HParams
    buffer_nbytes: int
    place: Callable


def state_shardings(setup: Setup, runs: bool) -> Any:
    """A :class:`TrainState`-shaped prefix of shardings: replay storage split along its shard
    axis (after the run axis when ``runs``), everything else replicated; None on one device."""
    p = setup.placement
    if p.mesh is None:
        return None
    rep = p.replicated()
    return TrainState(algo=rep, norm=rep, buffer=p.split(runs), gate=rep, hp=rep, key=rep, epoch=rep)


def jit_placed(setup: Setup, fn: Callable, runs: bool, *, takes_state: bool) -> Callable:
    """``jax.jit(fn)`` with the state laid out by :func:`state_shardings` (metrics replicated);
    a state argument is donated."""
    if setup.placement.mesh is None:
        return jax.jit(fn, donate_argnums=0) if takes_state else jax.jit(fn)
    state = state_shardings(setup, runs)
    if not takes_state:
        return jax.jit(fn, out_shardings=state)
    return jax.jit(fn, in_shardings=(state,), out_shardings=(state, setup.placement.replicated()), donate_argnums=0)


def make_train(cfg: Config, env: Env, controller: Controller | None = None) -> Trainer:
    """Builds the jitted init / epoch functions of ``cfg`` on ``env`` (see :class:`Trainer`)."""
    setup = make_setup(cfg, env, controller)
    default_hp = hparams(cfg, env.action_size)

    def seeded(seed, hp):
        return init_train_state(setup, jax.random.key(seed), hp)

    shared_jit = jit_placed(setup, vmap_runs(seeded, in_axes=(0, None)), True, takes_state=False)
    per_run_jit = jit_placed(setup, vmap_runs(seeded), True, takes_state=False)

    def init(seeds, hp=None):
        hp = default_hp if hp is None else hp
        per_run = jax.tree_util.tree_leaves(hp)[0].ndim > 0
        return (per_run_jit if per_run else shared_jit)(jnp.asarray(seeds, jnp.int32), hp)

    def place(ts, runs=True):
        shardings = state_shardings(setup, runs)
        return ts if shardings is None else sharding.put(ts, shardings)

    return Trainer(
        init=init,
        epoch=jit_placed(setup, lambda ts: train_runs_epoch(setup, ts), True, takes_state=True),
        setup=setup,
        hp=default_hp,
        buffer_nbytes=setup.buffer.nbytes(example_step(setup)),
        place=place,
    )
