"""rpl_jax.tracing.batched_like: the same values, batched wherever the key is."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rpl_jax.tracing import batched_like

LEAVES = {
    "float": jnp.array([0.0, -0.0, jnp.nan, -jnp.inf, 1.5]),
    "empty": jnp.zeros((3, 0, 2)),  # jnp.where returns these unbatched; MJX's data has many
    "scalar_int": jnp.int32(-7),
    "bool": jnp.array([True, False]),
    "uint": jnp.arange(4, dtype=jnp.uint32),
}
KEYS = jax.vmap(jax.random.key)(jnp.arange(3))


@pytest.mark.parametrize("name", list(LEAVES))
def test_each_leaf_keeps_its_bits_and_comes_out_batched(name):
    leaf = LEAVES[name]
    out = jax.vmap(lambda k: batched_like(leaf, k))(KEYS)
    assert out.shape == (3,) + leaf.shape and out.dtype == leaf.dtype
    for row in np.asarray(out):  # bit for bit: -0.0 stays -0.0, NaN stays NaN
        assert row.tobytes() == np.asarray(leaf).tobytes()
    # Unbatched, the constant leaf may leave a vmap with out_axes=None; batched, it may not.
    jax.vmap(lambda k: leaf, out_axes=None)(KEYS)
    with pytest.raises(ValueError, match="out_axes"):
        jax.vmap(lambda k: batched_like(leaf, k), out_axes=None)(KEYS)


def test_outside_a_vmap_and_with_raw_keys_it_is_the_identity():
    tree = dict(LEAVES)
    for key in (jax.random.key(0), jax.random.PRNGKey(0)):
        out = batched_like(tree, key)
        for name, leaf in tree.items():
            assert np.asarray(out[name]).tobytes() == np.asarray(leaf).tobytes()
