"""Test configuration: CPU only, small batches, compiled functions shared per session."""

import os

# Tests run on the CPU whatever accelerators the machine has (set before jax is imported).
os.environ.setdefault("JAX_PLATFORMS", "cpu")
# Compile-time flags for XLA:CPU (jax 0.10.2, 2-core AMD EPYC, measured on tests/test_train.py +
# tests/test_fetch.py with -n 2: 240 s -> 157 s, every test passing; a FetchPush rollout compiles in
# 10.5 s instead of 18.3 s and runs as fast). The classic loop emitters compile MJX's many small
# fusions faster than the newer fusion emitters, and LLVM at -O1 instead of -O2. Results may differ
# from the defaults in the last bits; tests that compare two runs compare runs under the same flags
# (the four-device sharding probe keeps the defaults, tests/test_sharding.py says why). XLA_FLAGS
# set by the caller replace these. XLA aborts the process on a flag it does not know, and the pip
# jaxlib 0.11.2 (Python 3.12) no longer has the emitter switch: each flag is kept only where a
# child process accepts it (~2 s, once per test session; the xdist workers inherit the result).
CPU_FLAGS = ("--xla_cpu_multi_thread_eigen=true", "--xla_cpu_use_fusion_emitters=false",
             "--xla_backend_optimization_level=1")


def known_xla_flags(flags):
    """The ``flags`` that this jaxlib's XLA accepts, tried all at once, then one by one."""
    import subprocess
    import sys

    def accepted(chosen):
        env = dict(os.environ, JAX_PLATFORMS="cpu", XLA_FLAGS=" ".join(chosen))
        probe = "import jax.numpy as jnp; jnp.zeros(1).block_until_ready()"
        return subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True).returncode == 0

    return list(flags) if accepted(flags) else [f for f in flags if accepted([f])]


if "XLA_FLAGS" not in os.environ:
    os.environ["XLA_FLAGS"] = " ".join(known_xla_flags(CPU_FLAGS))
# One persistent XLA cache per test session: test files that build the same program (the same
# env rollout, the same training epoch) compile it once. A fresh folder each session, so no
# entry survives from another version of the code; RPL_JAX_TEST_CACHE names a folder to keep.
# pytest-xdist workers (README: -n 2) inherit the folder from the controller, so they share it.
if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    import tempfile

    os.environ["JAX_COMPILATION_CACHE_DIR"] = os.environ.get("RPL_JAX_TEST_CACHE") or tempfile.mkdtemp(prefix="rpl_jax_xla_")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: long learning checks (still run in CI)")
