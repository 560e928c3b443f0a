"""``rpl-jax render (--env NAME [--controller NAME] | --policy RUN_DIR) --out FILE.gif|.mp4``.

Rolls episodes out in MJX, draws them with MuJoCo's offscreen renderer (EGL by default, see
:mod:`rpl_jax.headless_gl`) and writes one clip: the episodes tiled in a grid (or one after
another), the goal as a sphere, each tile's border green while its episode is successful.
``--policy`` takes a run directory (its seed with the best last evaluation) or one policy directory
(:mod:`rpl_jax.export`); the task then comes from the policy.
Arguments and the GL backend are checked before anything is compiled.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import pathlib

from rpl_jax.commands.acting import acting
from rpl_jax.commands.args import override_arg, positive_int_arg
from rpl_jax.paths import check_out_file


def add_render_parser(subparsers) -> argparse.ArgumentParser:
    """Adds the ``render`` sub-command to an ``argparse`` sub-parser group."""
    p = subparsers.add_parser("render", help="render episodes of a controller or policy to a GIF or MP4")
    p.add_argument("--env", default=None, help="task name (see `rpl-jax envs`); with --policy, the policy's")
    who = p.add_mutually_exclusive_group()
    who.add_argument("--controller", default=None, help="baseline controller of the task; 'random' or none for random actions")
    who.add_argument("--policy", default=None, metavar="RUN_DIR", help="trained run (first exported seed) or policy directory")
    p.add_argument("--episodes", type=positive_int_arg, default=4, help="episodes drawn, one tile each (default 4)")
    p.add_argument("--num-envs", type=positive_int_arg, default=None, help="episodes simulated at once (default: all)")
    p.add_argument("--steps", type=positive_int_arg, default=None, help="steps per episode (default: the task's horizon)")
    p.add_argument("--out", required=True, help="output file, .gif or .mp4")
    p.add_argument("--width", type=positive_int_arg, default=320, help="tile width in pixels")
    p.add_argument("--height", type=positive_int_arg, default=240, help="tile height in pixels")
    p.add_argument("--every", type=positive_int_arg, default=1, help="keep every k-th frame")
    p.add_argument("--fps", type=float, default=None, help="frames per second (default: real time)")
    p.add_argument("--layout", choices=("grid", "sequence"), default="grid")
    p.add_argument("--seed", type=int, default=0, help="PRNG seed of the episodes (default 0)")
    p.add_argument("--set", dest="overrides", type=override_arg, action="append", default=[],
                   metavar="KEY=VALUE", help="task option override, e.g. --set friction_range=[0.5,1.0]")
    p.set_defaults(func=run_render)
    return p


def run_render(args) -> int:
    """Runs the ``render`` command; bad values raise one ``ValueError`` before compiling."""
    from rpl_jax import headless_gl

    headless_gl.select_backend()  # before anything imports mujoco (envs and render import it)
    if args.policy is None and args.env is None:
        raise ValueError("give --env NAME (with a --controller, or random actions) or --policy RUN_DIR")
    if args.policy is not None and importlib.util.find_spec("rpl_jax.export") is None:
        raise ValueError(f"--policy {args.policy}: policy export is not available (no rpl_jax.export)")
    if args.fps is not None and not (args.fps > 0 and math.isfinite(args.fps)):
        raise ValueError(f"--fps must be a finite number > 0, got {args.fps}")
    check_out_file(args.out)
    headless_gl.check_backend()
    from rpl_jax import render

    out = render.check_video_path(args.out)
    env, env_name, _, policy, pstate = acting(args)

    import jax
    import mujoco

    try:  # before the rollout: a size the GL framebuffer cannot hold fails here
        renderer = render.FrameRenderer(env.mj_model, render.camera_for(env_name, env.mj_model), args.width, args.height)
    except mujoco.FatalError as e:
        raise ValueError(f"--width {args.width} --height {args.height}: the offscreen renderer cannot make frames of "
                         f"this size ({e}); choose smaller tiles") from None
    try:
        steps = args.steps or env.episode_length
        traj = render.record(env, policy, pstate, args.episodes, steps, jax.random.PRNGKey(args.seed), args.num_envs)
        clips = renderer.episodes(traj, args.every)
    finally:
        renderer.close()
    frames = render.tile(clips, args.layout)
    fps = args.fps or 1.0 / (env.dt * args.every)
    render.write_video(frames, out, fps)
    size = pathlib.Path(out).stat().st_size
    print(f"{out}: {len(frames)} frames {frames.shape[2]}x{frames.shape[1]}, {args.episodes} episode(s), "
          f"success at the last step {traj.success[:, -1].mean():.2f}, {size / 1024:.0f} KiB")
    return 0
