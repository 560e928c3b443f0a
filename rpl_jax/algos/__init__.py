"""Learners behind one interface (:class:`~rpl_jax.algos.common.Algo`)."""

from __future__ import annotations

from rpl_jax.algos.common import Algo, AlgoState, Batch, HParams
from rpl_jax.algos.ddpg import make_ddpg
from rpl_jax.algos.sac import make_sac
from rpl_jax.algos.td3 import make_td3

NAMES = ("ddpg", "td3", "sac")


def make_algo(cfg, action_size: int, init_log_std: float = 0.0) -> Algo:
    """Builds the learner named by ``cfg.name`` (an :class:`~rpl_jax.config.AlgoConfig`).

    In residual mode the actor's last layer is zero-initialised, so the residual starts at 0.
    """
    hidden = (cfg.hidden,) * cfg.depth
    if cfg.name == "ddpg":
        return make_ddpg(hidden, action_size, cfg.residual)
    if cfg.name == "td3":
        return make_td3(hidden, action_size, cfg.residual, cfg.td3.policy_delay)
    if cfg.name == "sac":
        sac = cfg.sac
        return make_sac(hidden, action_size, cfg.residual, sac.learn_alpha, sac.log_std_min, sac.log_std_max,
                        init_log_std)
    raise ValueError(f"unknown algo {cfg.name!r}; valid: {', '.join(NAMES)}")


__all__ = ["Algo", "AlgoState", "Batch", "HParams", "NAMES", "make_algo"]
