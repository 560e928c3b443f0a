"""FetchSlide controller diagnosis: why a strike misses.

Runs one batch of episodes of a slide controller with every physics substep recorded (puck
and gripper position and velocity), then reports per episode: the planned launch speed
``sqrt(2 mu g d)``, the puck's actual launch speed (peak horizontal speed), the launch
direction error, the puck's free-slide deceleration (fitted on the substeps after it leaves
the fingers), the final error split along and across the goal direction, spin and tilt, and
whether the puck was still moving at the end. The batch's keys are those of the rollout
command's first batch (``rpl-jax rollout --seed S``: batch 0 uses ``fold_in(PRNGKey(S), 0)``).

    JAX_PLATFORMS=cpu PYTHONPATH=. python benchmarks/slide_diagnose.py --controller slap --num-envs 128
    ... --params '{mu: 0.1, impact_ratio: 1.8}'   # controller parameter overrides
    ... --save out.npz                              # per-episode table for later analysis

Parameters are a traced argument of the jitted episode: ``--grid NAME=v1,v2,...`` sweeps one
parameter on the same episodes with one compile.
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp
import numpy as np
import yaml
from envs.mjx_quiet import mjx

import envs
from envs.env import VecEnv, WRAPPER_INFO_KEYS
from envs.fetch.base import DISPLACEMENT, goal_distance
from rpl_jax.controller_params import check_params

G = 9.81


def make_run(env_name: str, controller: str, n: int, overrides: dict | None = None):
    env, ctrl = envs.make_with_controller(env_name, controller, **(overrides or {}))
    venv = VecEnv(env, n)
    q, v = env._obj_qadr, env._obj_vadr

    def step_rec(state, action):
        """``FetchBase.step`` for one env, returning every substep's puck/grip state too."""
        a = jnp.clip(action, -1.0, 1.0)
        data = state.data
        grip = data.site_xpos[env._grip_site]
        target = jnp.clip(grip + DISPLACEMENT * a[:3] - env._grip_home, env._grip_ctrl_lo, env._grip_ctrl_hi)
        data = data.replace(ctrl=data.ctrl.at[:3].set(target))
        model = env._table_under(env.model_for(state.info["params"]), data)

        def sub(d, _):
            d = mjx.step(model, d)
            rec = {"puck_p": d.qpos[q:q + 3], "puck_q": d.qpos[q + 3:q + 7], "puck_v": d.qvel[v:v + 6],
                   "grip_p": d.qpos[env._grip_qadr] + env._grip_home, "grip_v": d.qvel[env._grip_vadr]}
            return d, rec

        data, rec = jax.lax.scan(sub, data, None, length=env.cfg.n_substeps)
        obs = env._obs(data, state.info["goal"])
        return state.replace(data=data, obs=obs), rec

    def run(key, params):
        k_reset, k_act = jax.random.split(key)
        state = venv.reset(k_reset)
        state = state.replace(info={k: x for k, x in state.info.items() if k not in WRAPPER_INFO_KEYS})
        cstate = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + x.shape), ctrl.init_state())
        obs0 = state.obs

        def body(carry, k):
            s, c = carry
            act, c = jax.vmap(lambda o, cs, kk: ctrl.step(o, cs, kk, params))(s.obs, c, jax.random.split(k, n))
            s, rec = jax.vmap(step_rec)(s, act)
            return (s, c), (rec, act, c["released"] if isinstance(c, dict) and "released" in c else jnp.zeros(n))

        (s, _), (rec, acts, released) = jax.lax.scan(body, (state, cstate), jax.random.split(k_act, env.episode_length))
        final = goal_distance(s.obs["achieved_goal"], s.info["goal"])
        return {"obs0": obs0, "goal": s.info["goal"], "final_puck": s.obs["achieved_goal"], "final_d": final,
                "rec": rec, "acts": acts, "released": released}

    return env, ctrl, jax.jit(run)


def analyse(out: dict, mu_plan: float, dt: float) -> dict:
    """Per-episode diagnosis arrays (numpy) from one batch's recording."""
    rec = {k: np.swapaxes(np.asarray(x), 1, 2) for k, x in out["rec"].items()}  # [T, n, S, ...] -> [T, S, n, ...]
    T, S, n = rec["puck_p"].shape[:3]
    flat = {k: x.reshape((T * S, n) + x.shape[3:]) for k, x in rec.items()}  # substep-major
    obs0 = np.asarray(out["obs0"]["observation"])
    goal = np.asarray(out["goal"])
    puck0 = obs0[:, 3:6]
    to_goal = goal[:, :2] - puck0[:, :2]
    d = np.linalg.norm(to_goal, axis=1)
    u = to_goal / d[:, None]
    perp = np.stack([-u[:, 1], u[:, 0]], axis=1)
    v_plan = np.sqrt(2 * mu_plan * G * d)
    # The launch speed that the pyramidal friction law needs (envs/fetch/controllers_slide_pick.py).
    v_pyr = np.sqrt(2 * mu_plan * G * np.abs(to_goal).max(axis=1))  # |V|^2 = 2 mu g max(|X|, |Y|)

    pv = flat["puck_v"][:, :, :2]
    speed = np.linalg.norm(pv, axis=-1)  # [TS, n]
    i_peak = np.argmax(speed, axis=0)
    v_peak = speed[i_peak, np.arange(n)]
    vel_peak = pv[i_peak, np.arange(n)]
    dir_err = np.arctan2(np.sum(vel_peak * perp, 1), np.sum(vel_peak * u, 1))  # rad, + = left of u
    # Contact: the puck is within reach of the pads' face (r_puck + the face's half depth, at
    # up to the face's half width aside) + 3 mm.
    sep = np.linalg.norm(flat["puck_p"][:, :, :2] - flat["grip_p"][:, :, :2], axis=-1)
    in_touch = sep < np.hypot(0.025 + 0.0135, 0.0149) + 0.003
    last_touch = np.array([np.max(np.nonzero(in_touch[:, i])[0]) if in_touch[:, i].any() else -1 for i in range(n)])
    first_touch = np.array([np.min(np.nonzero(in_touch[:, i])[0]) if in_touch[:, i].any() else -1 for i in range(n)])
    # Launch: the speed at the last substep in touch (the puck's speed as it leaves).
    v_launch = speed[np.maximum(last_touch, 0), np.arange(n)]
    # Free-slide deceleration: least squares of speed vs time on substeps after the last touch
    # while the puck moves faster than 0.1 m/s (and at least 10 substeps).
    decel = np.full(n, np.nan)
    stopped_at = np.full(n, np.nan)
    t_sub = np.arange(T * S) * dt
    for i in range(n):
        if last_touch[i] < 0:
            continue
        w = np.arange(last_touch[i] + 2, T * S)
        w = w[speed[w, i] > 0.1]
        if w.size >= 10:
            decel[i] = -np.polyfit(t_sub[w], speed[w, i], 1)[0]
        moving = np.nonzero(speed[:, i] > 0.01)[0]
        if moving.size:
            stopped_at[i] = (moving.max() + 1) * dt
    final = np.asarray(out["final_puck"])
    err = final[:, :2] - goal[:, :2]
    along = np.sum(err * u, 1)
    across = np.sum(err * perp, 1)
    wz = np.abs(flat["puck_v"][:, :, 5]).max(0)
    wxy = np.linalg.norm(flat["puck_v"][:, :, 3:5], axis=-1).max(0)
    qz = flat["puck_q"]  # tilt from the quaternion: angle of the body z axis from world z
    x_, y_ = qz[..., 1], qz[..., 2]
    tilt = np.arccos(np.clip(1 - 2 * (x_**2 + y_**2), -1, 1)).max(0)
    z_max = flat["puck_p"][:, :, 2].max(0)
    final_speed = speed[-1]
    # Gripper: speed at the first touch along u, and peak gripper speed.
    gv = np.linalg.norm(flat["grip_v"][:, :, :2], axis=-1)
    grip_touch = gv[np.maximum(first_touch, 0), np.arange(n)]
    # Substep of the first touch within its control step.
    touch_phase = np.where(first_touch >= 0, first_touch % S, -1)
    touch_step = np.where(first_touch >= 0, first_touch // S, -1)
    # Distance actually slid after the launch vs what v^2 / (2 a) predicts with the fit.
    launch_p = flat["puck_p"][np.maximum(last_touch, 0), np.arange(n), :2]
    slid = np.sum((final[:, :2] - launch_p) * u, 1)
    remaining = np.sum((goal[:, :2] - launch_p) * u, 1)
    return dict(d=d, v_plan=v_plan, v_pyr=v_pyr, v_peak=v_peak, v_launch=v_launch, dir_err=dir_err, decel=decel,
                along=along, across=across, final_d=np.asarray(out["final_d"]), wz=wz, wxy=wxy, tilt=tilt,
                z_max=z_max, final_speed=final_speed, stopped_at=stopped_at, grip_touch=grip_touch,
                touch_phase=touch_phase, touch_step=touch_step, slid=slid, remaining=remaining,
                goal_x=goal[:, 0], puck0=puck0, goal=goal, touched=first_touch >= 0)


def summarise(a: dict, threshold: float = 0.05) -> dict:
    q = lambda x: [round(float(v), 3) for v in np.nanpercentile(x, [5, 25, 50, 75, 95])]
    ok = a["final_d"] < threshold
    s = {
        "episodes": int(a["d"].size),
        "success": round(float(ok.mean()), 3),
        "mean_final_distance": round(float(a["final_d"].mean()), 4),
        "touched": round(float(a["touched"].mean()), 3),
        "launch/plan p5,25,50,75,95": q(a["v_launch"] / a["v_plan"]),
        "peak/plan": q(a["v_peak"] / a["v_plan"]),
        "launch/pyramid-law speed": q(a["v_launch"] / a["v_pyr"]),
        "decel_over_g (mu_eff)": q(a["decel"] / G),
        "needed_speed/launch (sqrt(2 a_fit remaining)/v_launch)": q(np.sqrt(2 * a["decel"] * np.maximum(a["remaining"], 0)) / a["v_launch"]),
        "dir_err_deg": q(np.degrees(a["dir_err"])),
        "along_err_m": q(a["along"]),
        "across_err_m": q(a["across"]),
        "rms_along": round(float(np.sqrt(np.mean(a["along"] ** 2))), 4),
        "rms_across": round(float(np.sqrt(np.mean(a["across"] ** 2))), 4),
        "share |along|>0.05": round(float((np.abs(a["along"]) > 0.05).mean()), 3),
        "share |across|>0.05": round(float((np.abs(a["across"]) > 0.05).mean()), 3),
        "overshoot share (along>0.05)": round(float((a["along"] > 0.05).mean()), 3),
        "undershoot share (along<-0.05)": round(float((a["along"] < -0.05).mean()), 3),
        "spin_z_max rad/s": q(a["wz"]),
        "spin_xy_max rad/s": q(a["wxy"]),
        "tilt_max_deg": q(np.degrees(a["tilt"])),
        "still moving at end (>0.01 m/s)": round(float((a["final_speed"] > 0.01).mean()), 3),
        "touch substep within its control step": np.bincount(a["touch_phase"][a["touch_phase"] >= 0], minlength=20).tolist(),
        "touch control step": q(a["touch_step"]),
        "success by d tercile": [round(float(ok[m].mean()), 3) for m in
                                 (a["d"] < np.percentile(a["d"], 33.3),
                                  (a["d"] >= np.percentile(a["d"], 33.3)) & (a["d"] < np.percentile(a["d"], 66.7)),
                                  a["d"] >= np.percentile(a["d"], 66.7))],
        "d tercile edges": [round(float(x), 3) for x in np.percentile(a["d"], [0, 33.3, 66.7, 100])],
    }
    return s


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="FetchSlide")
    p.add_argument("--controller", default="slap")
    p.add_argument("--num-envs", type=int, default=128)
    p.add_argument("--batches", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--params", default=None, help="inline YAML mapping of parameter overrides")
    p.add_argument("--grid", default=None, help="NAME=v1,v2,... : one summary per value, same episodes")
    p.add_argument("--set", action="append", default=[], help="task override KEY=YAML")
    p.add_argument("--save", default=None, help="write the per-episode arrays (.npz)")
    p.add_argument("--brief", action="store_true", help="grid: success and mean distance only")
    args = p.parse_args(argv)

    overrides = {k: yaml.safe_load(v) for k, v in (s.split("=", 1) for s in args.set)}
    env, ctrl, run = make_run(args.env, args.controller, args.num_envs, overrides)
    base = dict(ctrl.params)
    if args.params:
        base.update(check_params(ctrl, yaml.safe_load(args.params)))
    grid = [None]
    if args.grid:
        name, values = args.grid.split("=", 1)
        grid = [(name, float(x)) for x in values.split(",")]
    dt = env.cfg.timestep
    for item in grid:
        params = dict(base)
        if item:
            params.update(check_params(ctrl, {item[0]: item[1]}))
        params = jax.tree_util.tree_map(jnp.float32, params)
        t0 = time.perf_counter()
        parts = []
        for b in range(args.batches):
            out = jax.device_get(run(jax.random.fold_in(jax.random.PRNGKey(args.seed), b), params))
            parts.append(analyse(out, float(params["mu"]), dt))
        a = {k: np.concatenate([pp[k] for pp in parts]) for k in parts[0]}
        s = summarise(a, env.cfg.distance_threshold)
        s["seconds"] = round(time.perf_counter() - t0, 1)
        if item:
            s = {item[0]: item[1], **s}
        if args.brief:
            s = {k: s[k] for k in list(s)[:4]} | {"rms_along": s["rms_along"], "rms_across": s["rms_across"],
                                                   "launch/plan": s["launch/plan p5,25,50,75,95"],
                                                   "launch/pyr": s["launch/pyramid-law speed"]}
        print(json.dumps(s), flush=True)
        if args.save:
            np.savez(args.save if not item else args.save.replace(".npz", f"_{item[0]}_{item[1]}.npz"), **a)


if __name__ == "__main__":
    main()
