import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rpl_jax.buffer import make_episode_buffer

T = 5


def example():
    return {"obs": jax.ShapeDtypeStruct((2,), jnp.float32), "action": jax.ShapeDtypeStruct((1,), jnp.float32),
            "ep_id": jax.ShapeDtypeStruct((), jnp.int32)}


def episodes(first_id, n, t=T):
    """Episode ``first_id + i`` has obs [id, t] and action [id * 10 + t] at step t."""
    ids = jnp.arange(first_id, first_id + n, dtype=jnp.int32)
    steps = jnp.arange(t, dtype=jnp.float32)
    obs = jnp.stack(jnp.broadcast_arrays(ids[:, None].astype(jnp.float32), steps[None]), axis=-1)
    action = (ids[:, None] * 10 + steps[None])[..., None].astype(jnp.float32)
    return {"obs": obs, "action": action, "ep_id": jnp.broadcast_to(ids[:, None], (n, t))}


@pytest.fixture(scope="module")
def buf():
    return make_episode_buffer(capacity_episodes=7, episode_length=T, insert_size=3)


def test_factory_validates():
    with pytest.raises(ValueError, match="capacity_episodes"):
        make_episode_buffer(0, T, 1)
    with pytest.raises(ValueError, match="exceeds capacity"):
        make_episode_buffer(2, T, 3)
    with pytest.raises(ValueError, match="episode_length"):
        make_episode_buffer(4, 2.5, 1)


def test_nbytes_from_shapes(buf):
    assert buf.nbytes(example()) == 7 * (T * (2 * 4 + 4 + 4) + 4)
    state = buf.init(example())
    assert sum(x.nbytes for x in jax.tree_util.tree_leaves(state.data)) + state.length.nbytes == buf.nbytes(example())


def test_insert_wraps_around_and_keeps_capacity(buf):
    insert = jax.jit(buf.insert)
    state = buf.init(example())
    full = jnp.full((3,), T)
    for k in range(4):  # 12 episodes into 7 slots
        state = insert(state, episodes(3 * k, 3), full)
    assert int(state.size) == 7 and int(state.pos) == 12 % 7
    # Slot s holds the newest episode written there: ids 7..11 in slots 0..4, 5..6 in 5..6.
    np.testing.assert_array_equal(np.asarray(state.data["ep_id"][:, 0]), [7, 8, 9, 10, 11, 5, 6])
    # Every field of a slot comes from the same episode and step.
    ids = np.asarray(state.data["ep_id"])
    np.testing.assert_array_equal(np.asarray(state.data["obs"][..., 0]), ids)
    np.testing.assert_array_equal(np.asarray(state.data["action"][..., 0]), ids * 10 + np.arange(T))


def test_insert_checks_shapes(buf):
    state = buf.init(example())
    with pytest.raises(ValueError, match="does not match"):
        buf.insert(state, episodes(0, 2), jnp.full((2,), T))
    with pytest.raises(ValueError, match="lengths"):
        buf.insert(state, episodes(0, 3), jnp.full((4,), T))


def test_sampling_never_touches_unwritten_slots_or_invalid_steps(buf):
    state = buf.init(example())
    state = buf.insert(state, episodes(100, 3), jnp.array([T, 2, 1]))
    ep, t = jax.jit(buf.sample_indices, static_argnums=2)(state, jax.random.key(0), 20000)
    ep, t = np.asarray(ep), np.asarray(t)
    assert set(ep) == {0, 1, 2}
    lengths = np.array([T, 2, 1])
    assert np.all(t < lengths[ep]) and np.all(t >= 0)
    assert set(t[ep == 0]) == set(range(T))
    batch = buf.sample(state, jax.random.key(1), 64)
    np.testing.assert_array_equal(np.asarray(batch["obs"][:, 0]), np.asarray(batch["ep_id"]))
    assert np.all(np.asarray(batch["ep_id"]) >= 100)


def test_fetch_scale_insert_fits():
    """One insert of 4096 envs x 50 steps of FetchReach-sized transitions (jitted scatter)."""
    step = {"obs": {"observation": jax.ShapeDtypeStruct((10,), jnp.float32),
                    "achieved_goal": jax.ShapeDtypeStruct((3,), jnp.float32),
                    "desired_goal": jax.ShapeDtypeStruct((3,), jnp.float32)},
            "action": jax.ShapeDtypeStruct((4,), jnp.float32)}
    buf = make_episode_buffer(2 * 4096, 50, 4096)
    state = buf.init(step)
    eps = jax.tree_util.tree_map(lambda s: jnp.ones((4096, 50) + s.shape, s.dtype), step)
    state = jax.jit(buf.insert, donate_argnums=0)(state, eps, jnp.full((4096,), 50))
    state = jax.jit(buf.insert, donate_argnums=0)(state, eps, jnp.full((4096,), 50))
    assert int(state.size) == 8192 and int(state.pos) == 0
    assert float(state.data["action"].sum()) == 8192 * 50 * 4
