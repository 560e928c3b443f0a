"""Test configuration: CPU only, small batches, compiled functions shared per session."""

import os

# Tests run on the CPU whatever accelerators the machine has (set before jax is imported).
os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=true")

import pytest  # noqa: E402


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: long learning checks (still run in CI)")
