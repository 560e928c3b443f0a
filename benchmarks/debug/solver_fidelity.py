"""FetchPushImperfect's success under another MJX solver type: does a solver setting keep the task?

    python benchmarks/debug/solver_fidelity.py cg 8 8 > row.json   # SOLVER ITERATIONS LS_ITERATIONS

Prints one JSON row: the evaluation of 1,024 controller episodes on 256 envs from seed 0, with
the solver settings and the wall-clock. The Fetch tasks have no solver-type option (the asset's
Newton solver), so this script sets ``opt.solver`` on the task's loaded model and puts it in
MJX again; a debugging aid, not a task option.
"""

import json
import sys
import time

import jax
import mujoco

import envs
from envs.env import VecEnv
from envs.mjx_quiet import mjx
from rpl_jax.rollout import controller_policy, evaluate_episodes

SOLVERS = {"cg": mujoco.mjtSolver.mjSOL_CG, "newton": mujoco.mjtSolver.mjSOL_NEWTON}


def main() -> None:
    if len(sys.argv) != 4 or sys.argv[1] not in SOLVERS:
        sys.exit(f"usage: {sys.argv[0]} {{{','.join(SOLVERS)}}} ITERATIONS LS_ITERATIONS, got {sys.argv[1:]}")
    solver, its, ls = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    env, ctrl = envs.make_with_controller("FetchPush", "imperfect", solver_iterations=its, ls_iterations=ls)
    env.mj_model.opt.solver = SOLVERS[solver]
    env.mjx_model = mjx.put_model(env.mj_model)
    policy, pstate = controller_policy(ctrl)
    t0 = time.perf_counter()
    row = evaluate_episodes(VecEnv(env, 256), policy, pstate, 1024, jax.random.PRNGKey(0))
    row.update(solver=solver, iterations=its, ls_iterations=ls, wall_s=time.perf_counter() - t0)
    print(json.dumps(row))


if __name__ == "__main__":
    main()
