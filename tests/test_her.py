import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rpl_jax import her
from rpl_jax.buffer import make_episode_buffer

T, G = 6, 2
N_SAMPLES = 100_000


def compute_reward(ag, g):
    return -jnp.linalg.norm(ag - g, axis=-1)


def np_reward(ag, g):
    return -np.linalg.norm(ag - g, axis=-1)


@pytest.fixture(scope="module")
def filled():
    """A 5-slot buffer after 3 inserts of 2 (wrapped; slot 0 overwritten) with short episodes."""
    buf = make_episode_buffer(5, T, 2)
    rng = np.random.default_rng(0)
    step = {"obs": {"observation": jnp.zeros((3,)), "achieved_goal": jnp.zeros((G,)), "desired_goal": jnp.zeros((G,))},
            "action": jnp.zeros((1,)), "reward": jnp.zeros(()), "terminated": jnp.zeros(()), "goal_free": jnp.zeros(()),
            "next_obs": {"observation": jnp.zeros((3,)), "achieved_goal": jnp.zeros((G,))}}
    state = buf.init(step)
    for lengths in ([T, 3], [T, 1], [4, T]):
        eps = jax.tree_util.tree_map(lambda x: jnp.asarray(rng.standard_normal((2, T) + x.shape), jnp.float32), step)
        goal = jnp.asarray(rng.standard_normal((2, 1, G)), jnp.float32)
        eps["obs"]["desired_goal"] = jnp.broadcast_to(goal, (2, T, G))
        # Stored reward = goal reward + a goal-free term (the env contract); HER keeps the latter.
        eps["goal_free"] = jnp.asarray(rng.standard_normal((2, T)), jnp.float32)
        eps["reward"] = compute_reward(eps["next_obs"]["achieved_goal"], eps["obs"]["desired_goal"]) + eps["goal_free"]
        state = buf.insert(state, eps, jnp.asarray(lengths))
    return buf, state


@pytest.mark.parametrize("strategy", her.STRATEGIES)
def test_her_matches_numpy_reference(filled, strategy):
    buf, state = filled
    k = 4
    sample = jax.jit(lambda s, key: her.sample(buf, s, key, N_SAMPLES, strategy=strategy, p=her.relabel_p(k),
                                               compute_reward=compute_reward, goal_free=True))
    batch, idx = sample(state, jax.random.key(1))
    batch, idx = jax.tree_util.tree_map(np.asarray, (batch, idx))
    data = jax.tree_util.tree_map(np.asarray, state.data)
    length = np.asarray(state.length)
    size = int(state.size)

    ep, t, goal_t, relabelled = idx["ep"], idx["t"], idx["goal_t"], idx["relabelled"]
    assert np.all((ep >= 0) & (ep < size))
    assert np.all((t >= 0) & (t < length[ep]))
    if strategy == "future":
        lo, hi = t + 1, length[ep]
    elif strategy == "final":
        lo = hi = length[ep]
    else:
        lo, hi = np.ones_like(t), length[ep]
    assert np.all((goal_t >= lo) & (goal_t <= hi))
    assert abs(relabelled.mean() - (1 - 1 / (1 + k))) < 0.01

    # Slow reference, one sample at a time.
    ref_goal = np.empty((N_SAMPLES, G), np.float32)
    ref_reward = np.empty((N_SAMPLES,), np.float32)
    for i in range(N_SAMPLES):
        e, s = ep[i], t[i]
        g = data["next_obs"]["achieved_goal"][e, goal_t[i] - 1] if relabelled[i] else data["obs"]["desired_goal"][e, s]
        ref_goal[i] = g
        ref_reward[i] = np_reward(data["next_obs"]["achieved_goal"][e, s], g) + data["goal_free"][e, s]
    np.testing.assert_array_equal(batch["obs"]["desired_goal"], ref_goal)
    np.testing.assert_allclose(batch["reward"], ref_reward, rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(batch["next_obs"]["achieved_goal"], data["next_obs"]["achieved_goal"][ep, t])
    np.testing.assert_array_equal(batch["action"], data["action"][ep, t])


def test_future_offsets_are_uniform(filled):
    buf, state = filled
    _, idx = her.sample(buf, state, jax.random.key(2), N_SAMPLES, strategy="future", p=1.0,
                        compute_reward=compute_reward)
    full = np.asarray(state.length)[np.asarray(idx["ep"])] == T
    t, goal_t = np.asarray(idx["t"])[full], np.asarray(idx["goal_t"])[full]
    # Transitions at t = 0 of full episodes: goal index uniform over 1..T.
    counts = np.bincount(goal_t[t == 0], minlength=T + 1)[1:]
    assert counts.min() > 0.8 * counts.mean()


def test_unknown_strategy():
    with pytest.raises(ValueError, match="did you mean|valid"):
        her.goal_indices(jax.random.key(0), jnp.zeros(3, jnp.int32), jnp.ones(3, jnp.int32), "futur", 0.8)


def test_without_goal_free_terms_rewards_are_exactly_recomputed(filled):
    buf, state = filled
    batch, _ = jax.jit(lambda s, key: her.sample(buf, s, key, 4096, strategy="future", p=0.8,
                                                 compute_reward=compute_reward))(state, jax.random.key(2))
    expected = compute_reward(batch["next_obs"]["achieved_goal"], batch["obs"]["desired_goal"])
    np.testing.assert_array_equal(np.asarray(batch["reward"]), np.asarray(expected))
