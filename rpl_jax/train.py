"""The training loop: ``make_train(cfg, env) -> Trainer`` with a jitted, seed-vmappable epoch.

An epoch is one jitted call: a ``lax.scan`` over ``cycles_per_epoch`` cycles, each of which
collects one full episode per env (``num_envs x T`` steps, see :mod:`rpl_jax.evaluate`),
inserts it in the buffer, updates the normaliser, then runs ``updates_per_cycle`` gradient
updates (an inner ``lax.scan``). The deterministic evaluation and the critic gate close the
epoch. The evaluation is more phases of the same scan, rolling out the same ``num_envs``
envs (``ceil(num_eval_envs / num_envs)`` times, the first ``num_eval_envs`` episodes
counted), so the physics is traced and compiled once per epoch, not once for collection
and once for evaluation (:func:`train_epoch`). Nothing inside an epoch returns to the host;
per-epoch scalar metrics do.

NaN safety: diverged envs are reset by :class:`~envs.env.VecEnv` and their transitions
masked out of the buffer (``nan_resets`` counts them); an update whose loss is not finite is
skipped, leaving parameters and optimiser states unchanged (``skipped_updates`` counts them).
Both are per-epoch sums; the other metrics are means.

The functions below are module-level and pure in ``(setup, state, key)``; ``Setup`` holds
everything static (shapes, loop counts, env, learner, device layout), ``TrainState.hp`` the
traced coefficients.

Several devices (``train.devices``): the same functions, placed and constrained by
``Setup.placement`` (:mod:`rpl_jax.sharding`); the replay is then
:mod:`rpl_jax.sharded_buffer`'s.
"""

from __future__ import annotations

import dataclasses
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
from rpl_jax.config import Config, hparams
from rpl_jax.controller_params import with_params
from rpl_jax.evaluate import episode_stats, eval_values, rollout
from rpl_jax.normalizer import RunningStats, init_stats, normalize, update_stats
from rpl_jax.residual import compose, fresh_base, next_base
from rpl_jax.sharded_buffer import ShardedBuffer, draw_batch, make_sharded_buffer
from rpl_jax.sharding import Placement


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
class Setup:
    """Static part of a run, closed over by the jitted functions (never traced)."""

    cfg: Config
    env: Env
    controller: Controller | None
    venv: VecEnv
    eval_venv: VecEnv
    algo: Algo
    buffer: EpisodeBuffer | ShardedBuffer
    goal: bool
    obs_shapes: Any
    x_dim: int
    placement: Placement
    ride_venv: VecEnv | None = None
    """``train.eval_mode: ride``: the collection's VecEnv, ``num_envs + num_eval_envs`` envs."""

    @property
    def steps_per_epoch(self) -> int:
        return self.cfg.train.cycles_per_epoch * self.venv.num_envs * self.venv.episode_length

    @property
    def updates_per_epoch(self) -> int:
        return self.cfg.train.cycles_per_epoch * self.cfg.train.updates_per_cycle


def make_setup(cfg: Config, env: Env, controller: Controller | None = None) -> Setup:
    """Checks ``cfg`` against the task and builds the static pieces (nothing compiled)."""
    a, t = cfg.algo, cfg.train
    T = env.episode_length
    goal = bool(env.goal_conditioned)
    capacity = t.buffer_size // T
    errors = []
    if a.residual and controller is None:
        errors.append("algo.residual is true but no controller was given")
    if controller is not None and not a.residual:
        errors.append(f"controller {controller.name!r} given but algo.residual is false")
    if not goal and t.her_strategy != "none":
        errors.append(f"train.her_strategy={t.her_strategy!r} needs a goal-conditioned task; use 'none'")
    elif t.her_strategy != "none" and not env.unwrapped.relabelable:
        errors.append(f"train.her_strategy={t.her_strategy!r}: this task's reward depends on the episode's "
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
    if a.train_controller and (controller is None or controller.stateful or not controller.ranges):
        errors.append("algo.train_controller needs a stateless controller with tunable parameters (ranges)")
    devices = sharding.device_count(t.devices)
    shards = t.replay_shards or devices
    errors += sharding.layout_errors(cfg, devices, shards)
    if not errors and shards > 1 and capacity // shards < t.num_envs // shards:
        errors.append(f"train.buffer_size={t.buffer_size} holds {capacity // shards} episodes of T={T} per replay "
                      f"shard, fewer than the {t.num_envs // shards} envs feeding each of the {shards} shards")
    if errors:
        raise ValueError(f"{len(errors)} config error(s):\n  " + "\n  ".join(errors))
    if controller is not None and cfg.env.controller_params:
        controller = with_params(controller, cfg.env.controller_params)
    obs_shapes = jax.eval_shape(env.reset, jax.random.key(0)).obs
    x_dim = (obs_shapes["observation"].shape[-1] + obs_shapes["desired_goal"].shape[-1]) if goal else obs_shapes.shape[-1]
    if a.observe_base:
        x_dim += env.action_size  # the controller's action, appended to the policy input
    placement = sharding.make_placement(devices, shards)
    return Setup(
        cfg=cfg,
        env=env,
        controller=controller,
        venv=placement.vec_env(env, t.num_envs),
        eval_venv=placement.vec_env(env, t.num_eval_envs),
        algo=make_algo(a, env.action_size),
        buffer=make_sharded_buffer(capacity, T, t.num_envs, shards),
        goal=goal,
        obs_shapes=obs_shapes,
        x_dim=int(x_dim),
        placement=placement,
        ride_venv=placement.vec_env(env, t.num_envs + t.num_eval_envs) if t.eval_mode == "ride" else None,
    )


def example_step(setup: Setup) -> Any:
    """Shapes of one stored step of one env (what :func:`rpl_jax.evaluate.rollout` emits)."""
    f32 = lambda *s: jax.ShapeDtypeStruct(s, jnp.float32)  # noqa: E731
    obs = setup.obs_shapes
    next_obs = {"observation": obs["observation"], "achieved_goal": obs["achieved_goal"]} if setup.goal else obs
    step = {"obs": obs, "action": f32(setup.env.action_size), "reward": f32(), "terminated": f32(), "next_obs": next_obs}
    if setup.cfg.algo.observe_base:  # what compose(observe_base=True) records
        step["base"] = f32(setup.env.action_size)
        if setup.controller.stateful:
            step["next_cstate"] = jax.eval_shape(setup.controller.init_state)
    return step


def init_norm(setup: Setup) -> dict:
    if setup.goal:
        return {
            "observation": init_stats(setup.obs_shapes["observation"].shape[-1]),
            "goal": init_stats(setup.obs_shapes["desired_goal"].shape[-1]),
        }
    return {"obs": init_stats(setup.obs_shapes.shape[-1])}


def policy_input(setup: Setup, norm: dict, hp: HParams, obs: Any, base: jax.Array | None = None) -> jax.Array:
    """Clipped, normalised ``[observation, desired_goal]`` (or flat obs): ``[B, x_dim]``; with
    ``algo.observe_base`` the controller's actions ``base`` ``[B, A]`` are appended as they are."""
    if setup.cfg.algo.observe_base:
        if base is None:
            raise ValueError("algo.observe_base: policy_input needs the controller's actions (base)")
        return jnp.concatenate([policy_input_obs(setup, norm, hp, obs), base], axis=-1)
    return policy_input_obs(setup, norm, hp, obs)


def policy_input_obs(setup: Setup, norm: dict, hp: HParams, obs: Any) -> jax.Array:
    """The observation part of :func:`policy_input`."""
    eps = setup.cfg.algo.norm_eps

    def norm_one(stats: RunningStats, x):
        return normalize(stats, jnp.clip(x, -hp.obs_clip, hp.obs_clip), hp.norm_clip, eps)

    if setup.goal:
        return jnp.concatenate(
            [norm_one(norm["observation"], obs["observation"]), norm_one(norm["goal"], obs["desired_goal"])], axis=-1
        )
    return norm_one(norm["obs"], obs)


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
                explore_rows: int | None = None) -> Callable:
    """The batched env policy of the current parameters (see :func:`rpl_jax.residual.compose`).

    ``deterministic``: a Python bool, or a traced bool scalar: then both residuals are computed
    from one actor forward (:func:`rpl_jax.algos.common.split_act`) and selected, so one traced
    rollout serves exploring and evaluating. The key use is the same either way (a deterministic residual ignores its key).
    ``explore_rows`` (``train.eval_mode: ride``; ``deterministic`` is then ignored): the first
    ``explore_rows`` envs explore, with the noise of a batch of exactly that many envs (so the
    same key gives them the same noise, per-env ladder included, as a rollout of those envs
    alone), and the rest act deterministically."""

    def residual(obs, key, base=None):
        x = policy_input(setup, ts.norm, ts.hp, obs, base)
        if explore_rows is not None:  # one actor forward over all rows (Algo.act_rows)
            return setup.algo.act_rows(ts.algo, x, key, ts.hp, explore_rows)
        return setup.algo.act(ts.algo, x, key, ts.hp, deterministic)  # a traced bool: one forward too

    return compose(controller_learning.bound_controller(setup.controller, ts.algo), residual,
                   effective=setup.cfg.algo.effective_residual, observe_base=setup.cfg.algo.observe_base,
                   scale=ts.hp.residual_scale)


def init_train_state(setup: Setup, key: jax.Array, hp: HParams) -> TrainState:
    k_algo, k_run = jax.random.split(key)
    algo = setup.algo.init(k_algo, setup.x_dim, hp)
    if setup.cfg.algo.train_controller:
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


def collect(setup: Setup, ts: TrainState, key: jax.Array) -> tuple[TrainState, dict]:
    """One exploring episode per env, inserted in the buffer and the normaliser."""
    traj = rollout(setup.venv, make_policy(setup, ts, False), setup.controller, key, setup.goal)
    return insert_episodes(setup, ts, traj)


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
    strategy = setup.cfg.train.her_strategy

    def draw(ring: EpisodeBuffer, state: BufferState, k: jax.Array, n: int) -> dict:
        if setup.goal and strategy != "none":
            return her.sample(ring, state, k, n, strategy=strategy, p=ts.hp.her_p,
                              compute_reward=setup.env.compute_reward,
                              goal_free=setup.env.unwrapped.goal_free_reward)[0]
        return ring.sample(state, k, n)

    return setup.placement.constrain(draw_batch(setup.buffer, ts.buffer, key, setup.cfg.algo.batch_size, draw))


def to_batch(setup: Setup, ts: TrainState, tr: dict, key: jax.Array | None = None) -> Batch:
    """The learner's update :class:`Batch` of raw transitions ``tr`` (normalised inputs).

    With ``algo.observe_base`` the stored base is the one the controller drew at the step, and
    the next step's is :func:`rpl_jax.residual.next_base` on the (relabelled) next observation
    from the stored state, drawn with ``key``; ``algo.effective_residual`` clips through those."""
    a = setup.cfg.algo
    if setup.goal:
        next_obs = dict(tr["next_obs"], desired_goal=tr["obs"]["desired_goal"])
    else:
        next_obs = tr["next_obs"]
    base = next_b = None
    if a.observe_base:
        base = tr["base"]
        next_b = next_base(setup.controller, next_obs, tr.get("next_cstate"), key)
    elif a.effective_residual:
        base, next_b = fresh_base(setup.controller, tr["obs"]), fresh_base(setup.controller, next_obs)
    return Batch(
        x=policy_input(setup, ts.norm, ts.hp, tr["obs"], base),
        action=tr["action"],
        reward=tr["reward"],
        terminated=tr["terminated"],
        next_x=policy_input(setup, ts.norm, ts.hp, next_obs, next_b),
        base=base if a.effective_residual else None,
        next_base=next_b if a.effective_residual else None,
    )


# Per-epoch metrics summed over the epoch (the others are averaged).
COUNTS = ("nan_resets", "skipped_updates")
# A cycle's metrics of its collection (:func:`insert_episodes`); the rest of a cycle's
# non-count metrics are its updates' (:func:`learn`).
COLLECTED = ("train_success", "train_return")


def update_keys(setup: Setup, key: jax.Array) -> tuple[jax.Array, jax.Array | None, jax.Array]:
    """An update's ``(batch, base, learner)`` keys from its key; ``base`` is None unless
    ``algo.observe_base`` (the classic path keeps its keys)."""
    k_batch, k_update = jax.random.split(key)
    k_base = None
    if setup.cfg.algo.observe_base:  # static
        k_batch, k_base = jax.random.split(k_batch)
    return k_batch, k_base, k_update


def update(setup: Setup, ts: TrainState, key: jax.Array) -> tuple[AlgoState, dict]:
    """One gradient step of the learner on a fresh batch drawn with ``key``; skipped (state
    unchanged, ``skipped_updates`` = 1) when a loss or another update metric is not finite,
    or while a replay ring (a shard of a sharded replay) holds no episode: every episode of a
    collection can diverge at its first step, and a draw from an empty ring reads zeros whose
    recomputed reward is a success."""
    k_batch, k_base, k_update = update_keys(setup, key)
    return update_on(setup, ts, sample_transitions(setup, ts, k_batch), k_base, k_update, replay_ready(ts))


def replay_ready(ts: TrainState) -> jax.Array:
    """Whether every replay ring (each shard of a sharded replay) holds an episode."""
    return jnp.all(ts.buffer.size > 0)


def update_on(setup: Setup, ts: TrainState, tr: dict, k_base: jax.Array | None, k_update: jax.Array,
              ready: jax.Array) -> tuple[AlgoState, dict]:
    """:func:`update` on the raw transitions ``tr`` drawn already, with its other two keys
    (:func:`update_keys`) and :func:`replay_ready` of ``ts``; :func:`updates` draws a chunk of
    batches at once and checks the replay once a cycle (on a sharded replay, one all-reduce)."""
    batch = to_batch(setup, ts, tr, k_base)
    algo, metrics = setup.algo.update(ts.algo, batch, k_update, ts.hp, ts.gate.actor_on)
    if setup.cfg.algo.train_controller:
        on = actor_gate(ts.gate.actor_on, ts.algo.step, setup.algo.policy_delay)  # with the actor (TD3's delay)
        algo, c_metrics = controller_learning.update(setup.controller, setup.algo, algo, batch.x, tr["obs"], ts.hp, on)
        metrics = dict(metrics, **c_metrics)
    if setup.cfg.algo.target_update == "step":
        # With a delayed actor (TD3) the targets move with it, every policy_delay-th step
        # (Fujimoto et al. 2018), also while the critic gate holds the actor still.
        moved = update_targets(algo, ts.hp.polyak)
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
    per_update = setup.cfg.algo.batch_size * tree_nbytes(example_step(setup))
    n = setup.cfg.train.updates_per_cycle
    fit = max(1, SAMPLE_CHUNK_BYTES // max(per_update, 1))
    return max(c for c in range(1, min(n, fit) + 1) if n % c == 0)


def updates(setup: Setup, ts: TrainState, key: jax.Array) -> tuple[AlgoState, dict]:
    """One cycle's ``updates_per_cycle`` gradient updates (a ``lax.scan``); metrics ``[U]``.

    The buffer, normaliser and HER probability do not change during the cycle, so the updates'
    batches are drawn :func:`sample_chunk` at a time, one vmapped draw per chunk, each with its
    update's own batch key: the same transitions as drawing them one by one, in a few wide
    gathers instead of several small ones per update (on a GPU, a chain of small kernels)."""
    n = setup.cfg.train.updates_per_cycle
    chunk = sample_chunk(setup)
    keys = jax.random.split(key, n).reshape((n // chunk, chunk) + key.shape)
    ready = replay_ready(ts)  # the buffer does not change during the cycle

    def body(algo, drawn):
        tr, k_base, k_update = drawn
        return update_on(setup, ts.replace(algo=algo), tr, k_base, k_update, ready)

    def chunk_body(algo, ks):
        k_batch, k_base, k_update = jax.vmap(lambda k: update_keys(setup, k))(ks)
        trs = jax.vmap(lambda k: sample_transitions(setup, ts, k))(k_batch)
        return jax.lax.scan(body, algo, (trs, k_base, k_update))

    algo, metrics = jax.lax.scan(chunk_body, ts.algo, keys)
    return algo, jax.tree_util.tree_map(lambda m: m.reshape((n,) + m.shape[2:]), metrics)


def cycle(setup: Setup, ts: TrainState, key: jax.Array) -> tuple[TrainState, dict]:
    """Collect, then ``updates_per_cycle`` updates (inner scan), then (per-cycle) targets."""
    k_collect, k_updates = jax.random.split(key)
    traj = rollout(setup.venv, make_policy(setup, ts, False), setup.controller, k_collect, setup.goal)
    return cycle_after_rollout(setup, ts, traj, k_updates)


def cycle_after_rollout(setup: Setup, ts: TrainState, traj: dict, key: jax.Array) -> tuple[TrainState, dict]:
    """The rest of a cycle once its exploring rollout ``traj`` is done: insert, then
    :func:`learn` with ``key``."""
    ts, collect_metrics = insert_episodes(setup, ts, traj)
    ts, metrics = learn(setup, ts, key)
    return ts, {**collect_metrics, **metrics}


def learn(setup: Setup, ts: TrainState, key: jax.Array) -> tuple[TrainState, dict]:
    """A cycle's updates (inner scan) and (per-cycle) targets; the means of the applied
    updates' metrics (NaN when every update of the cycle was skipped) and the count of
    skipped ones."""
    algo, update_metrics = updates(setup, ts, key)
    if setup.cfg.algo.target_update == "cycle":
        algo = update_targets(algo, ts.hp.polyak)
    skipped = update_metrics.pop("skipped_updates")
    applied = jnp.sum(1.0 - skipped)
    # Means over the updates that were applied (a skipped update's metrics are not finite).
    metrics = {k: jnp.where(applied > 0, jnp.sum(jnp.where(skipped > 0, 0.0, v)) / jnp.maximum(applied, 1.0),
                            jnp.nan) for k, v in update_metrics.items()}
    return ts.replace(algo=algo), {**metrics, "skipped_updates": jnp.sum(skipped)}


def critic_values(setup: Setup, ts: TrainState, traj: dict) -> dict:
    """Per env ``[N]`` of a deterministic rollout ``traj``: the critic's prediction of the
    episode's value and the bootstrapped return it saw (:func:`rpl_jax.critic_gate.episode_values`)."""
    step, valid = traj["step"], traj["valid"]
    last = jnp.maximum(jnp.sum(valid, axis=1).astype(jnp.int32) - 1, 0)

    def at(x, index):
        return jnp.take_along_axis(x, jnp.reshape(index, (-1,) + (1,) * (x.ndim - 1)), axis=1)[:, 0]

    def q(index):
        obs = jax.tree_util.tree_map(lambda x: at(x, index), step["obs"])
        base = at(step["base"], index) if "base" in step else None
        x = policy_input(setup, ts.norm, ts.hp, obs, base)
        return jnp.min(setup.algo.q(ts.algo, x, at(step["action"], index)), axis=0)

    first = jnp.zeros_like(last)
    return critic_gate.episode_values(q(first), q(last), step["reward"], valid, ts.hp.gamma)


def evaluated_values(setup: Setup, ts: TrainState, traj: dict) -> dict:
    """What an evaluation reports per env of its deterministic rollout ``traj``: the episode
    values (:func:`rpl_jax.evaluate.eval_values`) and the critic's (:func:`critic_values`)."""
    return {**eval_values(traj), **critic_values(setup, ts, traj)}


def eval_chunks(setup: Setup) -> int:
    """Rollouts of the ``num_envs`` batch that hold the ``num_eval_envs`` evaluation episodes."""
    return -(-setup.cfg.train.num_eval_envs // setup.venv.num_envs)


def eval_keys(setup: Setup, key: jax.Array) -> jax.Array:
    """The evaluation rollouts' keys ``[eval_chunks]``: ``key`` itself when one rollout holds
    them all (so its first ``num_eval_envs`` episodes are those of ``evaluate`` on
    ``setup.eval_venv`` with ``key``: a key split over N envs starts with its split over n,
    under ``jax_threefry_partitionable``, JAX's default; with it off the episodes are other
    draws from the same distribution)."""
    chunks = eval_chunks(setup)
    return key[None] if chunks == 1 else jax.random.split(key, chunks)


def eval_due(setup: Setup, epoch: jax.Array) -> jax.Array | bool:
    """Whether ``train.eval_every`` evaluates after epoch ``epoch`` (always after the last)."""
    t = setup.cfg.train
    if t.eval_every == 1:
        return True
    return ((epoch + 1) % t.eval_every == 0) | (epoch + 1 >= t.epochs)


def eval_metrics(setup: Setup, values: dict) -> dict:
    """``eval_success``, ``eval_return`` and ``eval_final_<metric>`` (the env's metrics at the
    episodes' last steps): means over the first ``num_eval_envs`` episodes of the evaluation
    rollouts' per-env ``values`` (leaves ``[eval_chunks, num_envs]``)."""
    n = setup.cfg.train.num_eval_envs

    def mean(v):
        if setup.placement.mesh is None:
            return jnp.mean(jnp.reshape(v, (-1,))[:n])
        # Split env axis: a mask keeps the sum on each device (one all-reduce, no reshard).
        first = jnp.arange(v.size).reshape(v.shape) < n
        return jnp.sum(jnp.where(first, v, 0.0)) / n

    return {"eval_" + k: mean(v) for k, v in values.items()}


def evaluation(setup: Setup, ts: TrainState, key: jax.Array, epoch: jax.Array | None = None) -> dict:
    """The end-of-epoch evaluation on its own: what :func:`train_epoch`'s evaluation phases
    compute with ``key`` (the deterministic policy on :func:`eval_chunks` rollouts of
    ``setup.venv``, the first ``num_eval_envs`` episodes counted); NaN (and no env steps) on
    the epochs that ``train.eval_every`` skips. ``epoch`` (default ``ts.epoch``) decides: pass
    it unbatched when ``ts`` is one run inside a vmap, or the ``lax.cond`` becomes a select."""
    policy = make_policy(setup, ts, True)

    def chunk(_, k):
        return None, evaluated_values(setup, ts, rollout(setup.venv, policy, setup.controller, k, setup.goal))

    def run() -> dict:
        return eval_metrics(setup, jax.lax.scan(chunk, None, eval_keys(setup, key))[1])

    if setup.cfg.train.eval_every == 1:
        return run()

    def skipped() -> dict:
        return nans(jax.eval_shape(run))

    return jax.lax.cond(eval_due(setup, ts.epoch if epoch is None else epoch), run, skipped)


def nans(tree: Any) -> Any:
    """NaN-filled arrays of ``tree``'s shapes and dtypes (arrays or shape structs)."""
    return jax.tree_util.tree_map(lambda s: jnp.full(s.shape, jnp.nan, s.dtype), tree)


def epoch_keys(setup: Setup, ts: TrainState) -> tuple[TrainState, jax.Array, jax.Array, jax.Array]:
    """An epoch's keys from ``ts.key``: the state holding the next epoch's key, the cycles'
    collect and update keys ``[C]`` (per cycle, ``split`` of the cycle's key, as :func:`cycle`
    splits it) and the evaluation's key."""
    key, k_cycles, k_eval = jax.random.split(ts.key, 3)
    pairs = jax.vmap(jax.random.split)(jax.random.split(k_cycles, setup.cfg.train.cycles_per_epoch))
    return ts.replace(key=key), pairs[:, 0], pairs[:, 1], k_eval


def train_epoch(setup: Setup, ts: TrainState, epoch: jax.Array | None = None) -> tuple[TrainState, dict]:
    """One epoch (pure; jit / vmap it). Returns the new state and scalar metrics.

    One ``lax.scan`` over ``cycles_per_epoch + eval_chunks`` phases, each one rollout of the
    ``num_envs`` training envs, so the physics is traced and compiled once. A training phase
    explores, inserts its episodes and runs the cycle's updates (:func:`cycle`); an evaluation
    phase acts deterministically, stores nothing and updates nothing, and its per-env
    success and return make the evaluation metrics (:func:`evaluation` computes the same).
    The phase index is unbatched, so the ``lax.cond`` between the two stays a conditional
    under a vmap over runs. ``epoch``: see :func:`evaluation` (whose keys this uses).
    ``train.eval_mode: ride`` runs :func:`ride_epoch` instead."""
    if setup.ride_venv is not None:
        return ride_epoch(setup, ts)
    C = setup.cfg.train.cycles_per_epoch
    ts, k_collect, k_updates, k_eval = epoch_keys(setup, ts)
    k_eval_rollouts = eval_keys(setup, k_eval)
    rollout_keys = jnp.concatenate([k_collect, k_eval_rollouts])
    cycle_keys = jnp.concatenate([k_updates, k_eval_rollouts])  # unused by evaluation phases
    due = eval_due(setup, ts.epoch if epoch is None else epoch)

    def outputs(train_metrics, eval_values):
        return {"train": train_metrics, "eval": eval_values}

    # Shapes of a branch's outputs, recorded while lax.cond traces the branch that has them
    # (its first branch), so the other branch's NaN placeholders need no second trace of the
    # updates or the physics; eval_shape stands in if the order ever differs.
    shapes = {}

    def record(name, tree):
        shapes[name] = jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), tree)
        return tree

    def phase(ts, xs):
        i, k_rollout, k = xs
        evaluating = i >= C

        def active(ts):
            traj = rollout(setup.venv, make_policy(setup, ts, evaluating), setup.controller, k_rollout, setup.goal)

            def training(ts):
                values = jax.eval_shape(lambda s: evaluated_values(setup, s, traj), ts)  # computed only when evaluating
                ts, metrics = cycle_after_rollout(setup, ts, traj, k)
                return ts, outputs(record("train", metrics), nans(values))

            def evaluation_phase(ts):
                train = shapes.get("train") or jax.eval_shape(
                    lambda *a: cycle_after_rollout(setup, *a), ts, traj, k)[1]
                return ts, outputs(nans(train), evaluated_values(setup, ts, traj))

            return record("active", jax.lax.cond(~evaluating, training, evaluation_phase, ts))

        if due is True:
            return active(ts)

        def skipped(ts):  # an evaluation phase of an epoch that train.eval_every skips: no rollout
            return ts, nans((shapes["active"] if "active" in shapes else jax.eval_shape(active, ts))[1])

        return jax.lax.cond(~evaluating | due, active, skipped, ts)

    xs = (jnp.arange(C + k_eval_rollouts.shape[0]), rollout_keys, cycle_keys)
    ts, out = jax.lax.scan(phase, ts, xs)
    return close_epoch(setup, ts, out["train"], jax.tree_util.tree_map(lambda v: v[C:], out["eval"]))


def ride_epoch(setup: Setup, ts: TrainState) -> tuple[TrainState, dict]:
    """:func:`train_epoch` with ``train.eval_mode: ride``: a ``lax.scan`` over the cycles, each
    one rollout of ``setup.ride_venv``. Its first ``num_envs`` envs explore and make the
    cycle's episodes (:func:`cycle_after_rollout`; keys, resets and exploration noise as in
    :func:`train_epoch`, since a key split over more envs starts with its split over fewer
    under JAX's default ``jax_threefry_partitionable``; see :func:`eval_keys`);
    the last ``num_eval_envs`` act deterministically and are never stored. The first cycle's
    riding episodes are the epoch's evaluation: the policy the epoch started with."""
    N = setup.cfg.train.num_envs
    ts, k_collect, k_updates, _ = epoch_keys(setup, ts)

    def phase(ts, keys):
        k_rollout, k = keys
        policy = make_policy(setup, ts, False, explore_rows=N)
        traj = rollout(setup.ride_venv, policy, setup.controller, k_rollout, setup.goal)
        ts, metrics = cycle_after_rollout(setup, ts, jax.tree_util.tree_map(lambda x: x[:N], traj), k)
        return ts, (metrics, evaluated_values(setup, ts, jax.tree_util.tree_map(lambda x: x[N:], traj)))

    ts, (train_out, values) = jax.lax.scan(phase, ts, (k_collect, k_updates))
    return close_epoch(setup, ts, train_out, jax.tree_util.tree_map(lambda v: v[:1], values))


def close_epoch(setup: Setup, ts: TrainState, train_out: dict, eval_out: dict) -> tuple[TrainState, dict]:
    """The end of an epoch: the cycles' metrics (``train_out``, leaves ``[C]``) and the
    evaluation's (``eval_out``, per-env leaves ``[chunks, n]``), then the critic gate and guard
    (:mod:`rpl_jax.critic_gate`); the epoch counter advances. An update metric is the mean over
    the cycles that applied an update, NaN when none did."""
    C = setup.cfg.train.cycles_per_epoch
    live = train_out["skipped_updates"][:C] < setup.cfg.train.updates_per_cycle  # cycles that applied one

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
    """What :func:`make_train` returns.

    Attributes:
      init: ``init(key, hp=None) -> TrainState`` (jitted; ``hp`` defaults to the config's).
      epoch: ``epoch(ts) -> (ts, metrics)`` (jitted, ``ts`` donated).
      init_seeds: ``init_seeds(seeds [S] int, hp=None) -> TrainState`` with a leading seed
        axis; seed ``s`` equals ``init(jax.random.key(s))``.
      epoch_seeds: ``jit(vmap(epoch))`` over the seed axis, ``ts`` donated (all runs at one epoch).
      init_runs: ``init_runs(seeds [R] int, hp) -> TrainState`` where every ``hp`` leaf has
        the leading run axis too (a sweep: one run per (seed, coefficients) pair).
      setup: the static :class:`Setup`.
      buffer_nbytes: replay storage bytes of ONE seed.
      epoch_fn: the pure, unjitted ``epoch`` (for custom transforms; under a vmap its
        ``train.eval_every`` cond runs both branches, see :func:`evaluation`; vmap over runs
        with :func:`envs.env.vmap_runs`, as ``epoch_seeds`` does, or every env is reset at
        every control step, see :mod:`envs.env`).
      place: ``place(ts, runs=True) -> ts`` on the run's devices, laid out as the jitted
        functions want it (e.g. a state restored from a checkpoint); ``runs``: whether ``ts``
        has the leading seed / run axis. The identity on one device.
    """

    init: Callable
    epoch: Callable
    init_seeds: Callable
    epoch_seeds: Callable
    setup: Setup
    buffer_nbytes: int
    epoch_fn: Callable
    init_runs: Callable
    place: Callable


def state_shardings(setup: Setup, runs: bool) -> Any:
    """A :class:`TrainState`-shaped prefix of shardings: replay storage split along its shard
    axis (after the run axis when ``runs``), everything else replicated; None on one device."""
    p = setup.placement
    if p.mesh is None:
        return None
    rep = p.replicated()
    return TrainState(algo=rep, norm=rep, buffer=p.split(runs), gate=rep, hp=rep, key=rep, epoch=rep)


def _jit(setup: Setup, fn: Callable, runs: bool, *, takes_state: bool) -> Callable:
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

    def init_fn(key, hp):
        return init_train_state(setup, key, hp)

    def epoch_fn(ts):
        return train_epoch(setup, ts)

    def seeded(seed, hp):
        return init_fn(jax.random.key(seed), hp)

    def place(ts, runs=True):
        shardings = state_shardings(setup, runs)
        return ts if shardings is None else sharding.put(ts, shardings)

    init_jit = _jit(setup, init_fn, False, takes_state=False)
    seeds_jit = _jit(setup, vmap_runs(seeded, in_axes=(0, None)), True, takes_state=False)
    runs_jit = _jit(setup, vmap_runs(seeded), True, takes_state=False)
    return Trainer(
        init=lambda key, hp=None: init_jit(key, default_hp if hp is None else hp),
        epoch=_jit(setup, epoch_fn, False, takes_state=True),
        init_seeds=lambda seeds, hp=None: seeds_jit(jnp.asarray(seeds, jnp.int32), default_hp if hp is None else hp),
        epoch_seeds=_jit(setup, lambda ts: train_runs_epoch(setup, ts), True, takes_state=True),
        setup=setup,
        buffer_nbytes=setup.buffer.nbytes(example_step(setup)),
        epoch_fn=epoch_fn,
        init_runs=lambda seeds, hp: runs_jit(jnp.asarray(seeds, jnp.int32), hp),
        place=place,
    )
