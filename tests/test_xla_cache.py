"""Where the command line's persistent XLA cache goes (rpl_jax.xla_cache)."""

import os

from rpl_jax import xla_cache


def test_jax_variable_wins():
    env = {"JAX_COMPILATION_CACHE_DIR": "/some/where", "RPL_JAX_XLA_CACHE": "off"}
    assert xla_cache.cache_dir(env) == "/some/where"


def test_off_disables():
    for word in ("off", "0", "False", "no"):
        env = {"RPL_JAX_XLA_CACHE": word, "XDG_CACHE_HOME": "/c"}
        assert xla_cache.cache_dir(env) is None
        assert xla_cache.enable(env) is None
        assert "JAX_COMPILATION_CACHE_DIR" not in env


def test_folder_choice_and_default():
    assert xla_cache.cache_dir({"RPL_JAX_XLA_CACHE": "/tmp/x"}) == "/tmp/x"
    assert xla_cache.cache_dir({"XDG_CACHE_HOME": "/c"}) == os.path.join("/c", "rpl_jax", "xla")
    env = {"XDG_CACHE_HOME": "/c"}
    assert xla_cache.enable(env) == os.path.join("/c", "rpl_jax", "xla")
    assert env["JAX_COMPILATION_CACHE_DIR"] == os.path.join("/c", "rpl_jax", "xla")
    assert env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] == "1"
