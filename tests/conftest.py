"""Test configuration: CPU only, small batches, compiled functions shared per session."""

import os

# Tests run on the CPU whatever accelerators the machine has (set before jax is imported).
os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=true")
# One persistent XLA cache per test session: test files that build the same program (the same
# env rollout, the same training epoch) compile it once. A fresh folder each session, so no
# entry survives from another version of the code; RPL_JAX_TEST_CACHE names a folder to keep.
# pytest-xdist workers (README: -n 2) inherit the folder from the controller, so they share it.
if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    import tempfile

    os.environ["JAX_COMPILATION_CACHE_DIR"] = os.environ.get("RPL_JAX_TEST_CACHE") or tempfile.mkdtemp(prefix="rpl_jax_xla_")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")

import pytest  # noqa: E402


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: long learning checks (still run in CI)")
