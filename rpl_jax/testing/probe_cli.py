"""``python -m rpl_jax.testing.probe_cli ARGS``: the ``rpl-jax`` CLI with the probe tasks registered
(for subprocess tests: PointGoal trains in seconds on a CPU).

Tests call :func:`register` from a fixture, not at import: registering while pytest collects
would add the probe tasks to the per-task parametrisations of other test modules.
"""

import sys

import envs


def register() -> None:
    envs.register("PointGoal", "rpl_jax.testing.probe_envs:PointGoal")
    envs.register("DivergingPoint", "rpl_jax.testing.probe_envs:DivergingPoint")


if __name__ == "__main__":
    from rpl_jax.cli import main

    register()
    sys.exit(main(sys.argv[1:]))
