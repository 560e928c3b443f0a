"""The real gymnasium-robotics Fetch envs behind a pipe, for ``benchmarks/sim_to_sim.py``.

Runs in the reference environment (``benchmarks/sim_to_sim_venv.sh``: gymnasium-robotics
1.4.2 on C MuJoCo 3.3.7), never in the project's own, and imports nothing of rpl_jax. It reads
one JSON command per line on stdin and answers one JSON line on stdout:

  {"cmd": "make", "task": "FetchPush", "num_envs": 50, "friction": 0.1 | null}   -> {"ok": true}
  {"cmd": "reset", "seeds": [...], "object_xy": [[x, y], ...] | null, "goal": [[x, y, z], ...] | null}
  {"cmd": "step", "actions": [[dx, dy, dz, grip], ...]}
  {"cmd": "close"}

``reset`` and ``step`` answer ``{"observation": [...], "achieved_goal": [...],
"desired_goal": [...]}`` with one row per env. A reset's ``object_xy`` and ``goal``, when
given, replace what the env sampled (for episodes paired with another simulator's). ``friction``,
when given, becomes the sliding friction of the object and the table (MuJoCo takes the larger
of the two geoms'), as FetchPushSlippery's 0.1 table.
"""

from __future__ import annotations

import json
import sys

import gymnasium as gym
import gymnasium_robotics
import numpy as np

gym.register_envs(gymnasium_robotics)


class Batch:
    def __init__(self, task: str, num_envs: int, friction=None):
        self.envs = [gym.make(f"{task}-v4").unwrapped for _ in range(num_envs)]
        if friction is not None:
            for env in self.envs:
                for g in range(env.model.ngeom):
                    body = env.model.body(env.model.geom_bodyid[g]).name
                    if body in ("object0", "table0"):
                        env.model.geom_friction[g, 0] = float(friction)

    def _obs(self, obs_list):
        return {k: np.stack([o[k] for o in obs_list]).tolist() for k in ("observation", "achieved_goal", "desired_goal")}

    def reset(self, seeds, object_xy=None, goal=None):
        out = []
        for i, (env, seed) in enumerate(zip(self.envs, seeds)):
            obs, _ = env.reset(seed=int(seed))
            if object_xy is not None and env.has_object:
                q = env._utils.get_joint_qpos(env.model, env.data, "object0:joint").copy()
                q[:2] = object_xy[i]
                env._utils.set_joint_qpos(env.model, env.data, "object0:joint", q)
                env._mujoco.mj_forward(env.model, env.data)
            if goal is not None:
                env.goal = np.asarray(goal[i], np.float64)
            out.append(env._get_obs())
        return self._obs(out)

    def step(self, actions):
        out = []
        for env, a in zip(self.envs, actions):
            obs, *_ = env.step(np.asarray(a, np.float32))
            out.append(obs)
        return self._obs(out)


def main() -> None:
    batch = None
    for line in sys.stdin:
        msg = json.loads(line)
        cmd = msg["cmd"]
        try:
            if cmd == "make":
                batch = Batch(msg["task"], int(msg["num_envs"]), msg.get("friction"))
                reply = {"ok": True}
            elif cmd == "reset":
                reply = batch.reset(msg["seeds"], msg.get("object_xy"), msg.get("goal"))
            elif cmd == "step":
                reply = batch.step(msg["actions"])
            elif cmd == "close":
                break
            else:
                reply = {"error": f"unknown command {cmd!r}"}
        except Exception as e:  # the client prints it and stops
            reply = {"error": f"{type(e).__name__}: {e}"}
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
