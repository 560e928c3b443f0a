"""``train.keep_best``: each run's best-evaluated policy so far, in ``RUN_DIR/policy_best/``.

DDPG's policy can swing from one epoch to the next (over the sticky pick-and-place controller
an epoch at 1.00 was followed by one at 0.77), so the policy exported after the last epoch is
not always the best one the run held. With ``train.keep_best`` the runner hands every epoch to
:class:`BestPolicies`, which exports a run's end-of-epoch policy to ``policy_best/seed_<s>/``
whenever its ``eval_success`` is above the best so far (the first evaluated epoch always is).
The policy's ``policy.yaml`` records the epoch and that score. Epochs without an evaluation
(``train.eval.every``) and epochs whose actor the evaluation guard rejected (their
evaluated policy is not the one the run keeps) are passed over.

The score chose the policy, so it is an optimistic estimate of it: ``rpl-jax eval
RUN_DIR/policy_best`` measures it on fresh episodes. On ``--resume`` the scores already in
``policy_best`` are the ones to beat; an exact resume replays the same epochs, so it exports
nothing twice.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from rpl_jax.export import POLICY_FILE, export_policies, read_meta

FOLDER = "policy_best"


class BestPolicies:
    """The ``after_epoch`` hook of :func:`rpl_jax.runner.run_epochs` for one run directory.

    ``seeds`` are the directory's seeds, ``part`` their slice of the run axis (a sweep point's
    runs; default all), ``resume``: read the scores already exported."""

    def __init__(self, run_dir: str, cfg: Any, seeds: list[int], part: slice | None = None, *, resume: bool = False):
        self.run_dir, self.cfg, self.seeds = run_dir, cfg, list(seeds)
        self.part = part or slice(0, len(self.seeds))
        self.best = [-math.inf] * len(self.seeds)
        if resume:
            for j, seed in enumerate(self.seeds):
                path = os.path.join(run_dir, FOLDER, f"seed_{seed}")
                if os.path.isfile(os.path.join(path, POLICY_FILE)):
                    score = read_meta(path).get("eval_success")
                    if score is not None:
                        self.best[j] = float(score)

    def improved(self, metrics: dict) -> dict[int, float]:
        """``{j: eval_success}`` of this directory's runs whose epoch beat their best."""
        success = np.asarray(metrics["eval_success"], np.float64)
        accepted = np.asarray(metrics.get("actor_kept", np.ones_like(success)), np.float64)
        success, accepted = success[self.part], accepted[self.part]
        return {j: float(v) for j, (v, ok) in enumerate(zip(success, accepted))
                if np.isfinite(v) and ok > 0 and v > self.best[j]}

    def __call__(self, done: int, ts: Any, metrics: dict) -> None:
        scores = self.improved(metrics)
        if scores:
            export_policies(self.run_dir, self.cfg, ts, self.seeds, done, self.part, folder=FOLDER, scores=scores)
            for j, v in scores.items():
                self.best[j] = v
