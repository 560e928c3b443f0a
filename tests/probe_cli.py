"""``python tests/probe_cli.py ARGS``: the ``rpl-jax`` CLI with the probe tasks registered
(for subprocess tests: PointGoal trains in seconds on a CPU).

Tests call :func:`register` from a fixture, not at import: registering while pytest collects
would add the probe tasks to the per-task parametrisations of other test modules.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import envs  # noqa: E402


def register() -> None:
    envs.register("PointGoal", "probe_envs:PointGoal")
    envs.register("DivergingPoint", "probe_envs:DivergingPoint")


if __name__ == "__main__":
    from rpl_jax.cli import main

    register()
    sys.exit(main(sys.argv[1:]))
