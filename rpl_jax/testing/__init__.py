"""Test support shipped with the package: probe tasks with analytic values (``probe_envs``)
for checking learners, a walk over a traced program's primitives (``jaxprs``), and the helpers the test suite runs in-process or as subprocesses
(``python -m rpl_jax.testing.probe_cli``, ``python -m rpl_jax.testing.sharding_probe``)."""
