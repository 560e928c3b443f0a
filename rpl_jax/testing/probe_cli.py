"""``python -m rpl_jax.testing.probe_cli ARGS``: the ``rpl-jax`` CLI with the probe tasks registered
(for subprocess tests: PointGoal trains in seconds on a CPU).

Tests call :func:`register` from a fixture, not at import: registering while pytest collects
would add the probe tasks to the per-task parametrisations of other test modules.
"""

import sys

import envs


def tiny_config(**train) -> dict:
    """A PointGoal run that trains in seconds (2 epochs of 2 cycles x 5 updates, checkpointed
    every epoch), as a nested config dict; ``train`` overrides its ``train:`` entries."""
    return {
        "env": {"name": "PointGoal"},
        "algo": {"hidden": 16, "depth": 1, "batch_size": 32, "target_update": "step", "action_l2": 0.05},
        "train": {"num_envs": 4, "eval": {"envs": 4}, "epochs": 2, "cycles_per_epoch": 2, "updates_per_cycle": 5,
                  "buffer_size": 200, "checkpoint_every": 1, **train},
    }


def register() -> None:
    envs.register("PointGoal", "rpl_jax.testing.probe_envs:PointGoal")
    envs.register("DivergingPoint", "rpl_jax.testing.probe_envs:DivergingPoint")


if __name__ == "__main__":
    from rpl_jax.commands.main import main

    register()
    sys.exit(main(sys.argv[1:]))
