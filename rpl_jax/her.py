"""Hindsight experience replay at batch time, pure JAX.

Convention: goal index ``t'`` of a transition at step ``t`` lies in ``[t + 1, L]`` (L = the
episode's valid length) and names the achieved goal AFTER step ``t' - 1``, i.e.
``next_obs["achieved_goal"][t' - 1]`` (HER baselines' ``ag[t + 1 + offset]``). In terms of
``j = t' - 1``, an index into the stored next achieved goals:

- ``future``: ``j ~ U{t, ..., L - 1}`` (the very next achieved goal is allowed);
- ``final``: ``j = L - 1``;
- ``episode``: ``j ~ U{0, ..., L - 1}``.

Each sampled transition is relabelled with probability ``relabel_p = 1 - 1 / (1 + k)``
(k = 4 gives 0.8). Goals only come from the same buffer slot and its valid steps, and the
buffer replaces a slot atomically, so no goal can come from another, unfinished or
overwritten episode. Rewards of the whole batch are recomputed with
``compute_reward(next_achieved_goal, goal)``.
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp

from rpl_jax.buffer import BufferState, EpisodeBuffer

STRATEGIES = ("future", "final", "episode")


def relabel_p(k: float) -> float:
    """Probability of relabelling a transition for ``k`` hindsight goals per real one."""
    return 1.0 - 1.0 / (1.0 + k)


def goal_indices(key: jax.Array, t: jax.Array, length: jax.Array, strategy: str, p: jax.Array | float):
    """Next-achieved-goal index ``j`` ``[B]`` and relabel mask ``[B]`` (bool).

    ``t``, ``length``: ``[B]`` int32 step and valid length of each sampled transition.
    """
    if strategy not in STRATEGIES:
        raise ValueError(f"unknown HER strategy {strategy!r}; valid: {', '.join(STRATEGIES)}")
    k_mask, k_j = jax.random.split(key)
    mask = jax.random.uniform(k_mask, t.shape) < p
    u = jax.random.uniform(k_j, t.shape)
    last = length - 1
    if strategy == "future":
        j = t + jnp.floor(u * (length - t)).astype(jnp.int32)
    elif strategy == "final":
        j = last
    else:
        j = jnp.floor(u * length).astype(jnp.int32)
    return jnp.clip(j, 0, last), mask


def sample(
    buffer: EpisodeBuffer,
    state: BufferState,
    key: jax.Array,
    batch_size: int,
    *,
    strategy: str,
    p: jax.Array | float,
    compute_reward: Callable[[jax.Array, jax.Array], jax.Array],
    goal_free: bool = False,
) -> tuple[Any, dict]:
    """A relabelled batch (leaves ``[batch_size, ...]``) and ``{"ep", "t", "goal_t",
    "relabelled"}`` (the indices drawn, for tests and diagnostics).

    The batch's ``obs["desired_goal"]`` and ``reward`` are replaced; the goal is constant
    within an episode, so it is the next step's desired goal as well. With ``goal_free``
    (static; ``Env.goal_free_reward``) the stored reward's goal-free terms are kept: reward =
    stored - compute_reward(original goal) + compute_reward(new goal).
    """
    k_idx, k_her = jax.random.split(key)
    ep, t = buffer.sample_indices(state, k_idx, batch_size)
    batch = buffer.gather(state, ep, t)
    j, mask = goal_indices(k_her, t, state.length[ep], strategy, p)
    hindsight = state.data["next_obs"]["achieved_goal"][ep, j]
    goal = jnp.where(mask[:, None], hindsight, batch["obs"]["desired_goal"])
    obs = dict(batch["obs"], desired_goal=goal)
    next_ag = batch["next_obs"]["achieved_goal"]
    reward = compute_reward(next_ag, goal)
    if goal_free:  # static: the stored reward holds goal-free terms (env.goal_free_reward); keep them
        reward = batch["reward"] - compute_reward(next_ag, batch["obs"]["desired_goal"]) + reward
    reward = reward.astype(batch["reward"].dtype)
    batch = dict(batch, obs=obs, reward=reward)
    return batch, {"ep": ep, "t": t, "goal_t": j + 1, "relabelled": mask}
