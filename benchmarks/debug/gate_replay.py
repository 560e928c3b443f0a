"""Replays burn-in gate rules on a run's logged critic losses (benchmarks/NOTES.md section 6).

    python benchmarks/debug/gate_replay.py RUN_DIR_OR_METRICS_CSV [...] [--min-epochs 3] [--beta 0.005]

Before the gate opens the actor is frozen, so the critic's losses do not depend on the rule:
every rule's opening epoch can be read off the losses logged up to the epoch the actor
actually started. Each rule runs through ``rpl_jax.residual.burn_in_step``, the training's own
gate; the seed's rule gives back the logged start epochs, which checks the replay. Prints one
line per rule: the start epoch of each seed (-1: not within the logged epochs).
"""

import argparse
import os
import sys

import jax.numpy as jnp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from dip_summary import rows_by_seed  # noqa: E402

from rpl_jax.residual import burn_in_step, init_burn_in  # noqa: E402

RULES = {"seed (logged rule)": ("seed", 0), "not_rising": ("not_rising", 0), "seed, cap 8": ("seed", 8)}


def replay(rows, rule, cap, min_epochs, beta):
    rows = sorted(rows, key=lambda r: int(float(r["epoch"])))
    logged = int(float(rows[-1]["actor_start_epoch"]))
    gate = init_burn_in(True)
    for r in rows:
        epoch = int(float(r["epoch"]))
        if 0 <= logged <= epoch:  # from here on the losses depend on the logged rule's actor
            break
        gate = burn_in_step(gate, jnp.float32(float(r["critic_loss"])), jnp.int32(epoch), jnp.float32(beta),
                            min_epochs, cap, rule)
        if bool(gate.actor_on):
            break
    return int(gate.start_epoch), logged


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+")
    ap.add_argument("--min-epochs", type=int, default=3)
    ap.add_argument("--beta", type=float, default=0.005)
    args = ap.parse_args(argv)
    for path in args.paths:
        seeds = rows_by_seed(path)
        print(path)
        for name, (rule, cap) in RULES.items():
            got = [replay(rows, rule, cap, args.min_epochs, args.beta) for _, rows in sorted(seeds.items())]
            print(f"  {name:20s}", ", ".join(str(start) for start, _ in got))
        print(f"  {'logged':20s}", ", ".join(str(logged) for _, logged in got))


if __name__ == "__main__":
    main()
