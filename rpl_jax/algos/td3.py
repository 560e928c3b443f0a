"""TD3: DDPG's actor and exploration, plus clipped double Q, target policy smoothing and
delayed actor updates (every ``policy_delay`` gradient steps, gated by a select)."""

from __future__ import annotations

from rpl_jax.algos.common import Algo
from rpl_jax.algos.ddpg import make_deterministic


def make_td3(hidden, action_size: int, zero_last: bool, policy_delay: int) -> Algo:
    return make_deterministic("td3", hidden, action_size, zero_last, 2, True, policy_delay)
