"""Videos of MJX rollouts drawn by MuJoCo's own offscreen renderer.

:func:`record` runs episodes of a per-env policy (a controller, random actions, or a loaded
:class:`~rpl_jax.policy.ResidualPolicy`'s ``act``) and keeps what drawing needs;
:class:`FrameRenderer` draws each state from the task's fixed camera (:data:`CAMERAS`);
:func:`tile` and :func:`write_video` assemble and save the clip (GIF via Pillow, MP4 via
imageio-ffmpeg). Needs a GL backend: see :mod:`rpl_jax.headless_gl` (set ``MUJOCO_GL`` before
importing this).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import pathlib
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from envs.env import Env
from rpl_jax.rollout import PolicyFn

VIDEO_SUFFIXES = (".gif", ".mp4")
SUCCESS_RGB = (40, 200, 60)
FAILURE_RGB = (110, 110, 110)


@dataclasses.dataclass(frozen=True)
class CameraSpec:
    """A fixed free camera; ``None`` fields take ``mujoco.mjv_defaultFreeCamera``'s value
    (looking at the model's centre from 1.5 x its extent)."""

    lookat: tuple[float, float, float] | None = None
    distance: float | None = None
    azimuth: float | None = None
    elevation: float | None = None

    def camera(self, model: mujoco.MjModel) -> mujoco.MjvCamera:
        cam = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(model, cam)
        if self.lookat is not None:
            cam.lookat[:] = self.lookat
        for name in ("distance", "azimuth", "elevation"):
            if getattr(self, name) is not None:
                setattr(cam, name, getattr(self, name))
        return cam


# Env-name prefix -> camera; the longest matching prefix wins, others get CameraSpec().
# Tasks add theirs with ``CAMERAS["MyTask"] = CameraSpec(...)``.
CAMERAS: dict[str, CameraSpec] = {
    # The table from the front left, slightly from above (gymnasium Fetch's view, closer),
    # high enough for lifted pick-and-place goals; Reach works in the air above the table.
    "Fetch": CameraSpec(lookat=(1.3, 0.75, 0.5), distance=1.2, azimuth=150.0, elevation=-25.0),
    "FetchReach": CameraSpec(lookat=(1.3, 0.75, 0.62), distance=1.0, azimuth=150.0, elevation=-20.0),
    "FetchSlide": CameraSpec(lookat=(1.55, 0.75, 0.42), distance=1.5, azimuth=150.0, elevation=-35.0),  # long table
    "Pusher": CameraSpec(azimuth=90.0, elevation=-90.0),  # top-down on the planar arm
    "ScrewCap": CameraSpec(lookat=(0.0, 0.0, -0.015), distance=0.13, azimuth=90.0, elevation=-15.0),  # side
    # The nut's start and the peg side by side, from the front and above.
    "NutAssembly": CameraSpec(lookat=(0.06, -0.13, 0.85), distance=0.65, azimuth=100.0, elevation=-35.0),
    # Both hands from the side: the peg coming in from the left, the panel on the right.
    "PegInHole": CameraSpec(lookat=(0.1, 0.0, 0.95), distance=0.8, azimuth=110.0, elevation=-20.0),
}


def camera_for(env_name: str, model: mujoco.MjModel) -> mujoco.MjvCamera:
    """The fixed camera of ``env_name`` (longest prefix in :data:`CAMERAS`)."""
    matches = [p for p in CAMERAS if env_name.startswith(p)]
    spec = CAMERAS[max(matches, key=len)] if matches else CameraSpec()
    return spec.camera(model)


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """Recorded episodes, host arrays with leading ``[N episodes, T + 1 frames]`` (frame 0 is
    the reset state). After a termination the terminal frame is repeated.

    Attributes:
      qpos: ``[N, T+1, nq]``.
      mocap_pos: ``[N, T+1, nmocap, 3]``.
      mocap_quat: ``[N, T+1, nmocap, 4]``.
      goal: ``[N, T+1, g]`` desired goal, or None for tasks that are not goal-conditioned.
      success: ``[N, T+1]`` the task's ``is_success`` metric (0 where it has none).
    """

    qpos: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray
    goal: np.ndarray | None
    success: np.ndarray

    @property
    def num_episodes(self) -> int:
        return self.qpos.shape[0]


def _snapshot(env: Env, state: Any) -> dict:
    d = state.data
    out = {
        "qpos": d.qpos,
        "mocap_pos": d.mocap_pos,
        "mocap_quat": d.mocap_quat,
        "success": state.metrics.get("is_success", jnp.zeros_like(state.reward)),
        "done": state.done,
    }
    if env.goal_conditioned:
        out["goal"] = state.obs["desired_goal"]
    return out


def make_record_fn(env: Env, policy: PolicyFn, pstate0: Any, num_envs: int, steps: int):
    """A jitted ``key -> {name: [T+1, N, ...]}`` of ``steps`` steps in ``num_envs`` envs (one
    episode each: no auto-reset, so the last frame is the episode's own final state), keeping
    per env and step what drawing needs (``qpos``, mocap poses, the goal, ``is_success``)."""

    def run(key):
        k_reset, k_act = jax.random.split(key)
        state = jax.vmap(env.reset)(jax.random.split(k_reset, num_envs))
        pstate = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (num_envs,) + jnp.shape(x)), pstate0)

        def body(carry, k):
            state, pstate = carry
            action, pstate = jax.vmap(policy)(state.obs, pstate, jax.random.split(k, num_envs))
            state = jax.vmap(env.step)(state, action)
            return (state, pstate), _snapshot(env, state)

        _, rest = jax.lax.scan(body, (state, pstate), jax.random.split(k_act, steps))
        first = _snapshot(env, state)
        return jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), first, rest)

    return jax.jit(run)


def _hold_after_termination(arrays: dict) -> dict:
    """Repeats each episode's terminal frame over the frames after it (``[N, T+1, ...]``)."""
    done = arrays.pop("done") > 0
    n, frames = done.shape
    ended = np.cumsum(done, axis=1) - done > 0  # frames after the first terminal one
    first_done = np.where(done.any(axis=1), done.argmax(axis=1), frames - 1)
    index = np.where(ended, first_done[:, None], np.arange(frames)[None, :])
    return {k: np.take_along_axis(v, index.reshape(index.shape + (1,) * (v.ndim - 2)), axis=1)
            for k, v in arrays.items()}


def record(env: Env, policy: PolicyFn, pstate0: Any, episodes: int, steps: int, key: jax.Array,
           num_envs: int | None = None) -> Trajectory:
    """``episodes`` episodes of ``steps`` steps, run ``num_envs`` (default all) at a time."""
    num_envs = num_envs or episodes
    fn = make_record_fn(env, policy, pstate0, num_envs, steps)
    batches = [jax.device_get(fn(jax.random.fold_in(key, i))) for i in range(math.ceil(episodes / num_envs))]
    arrays = {k: np.concatenate([np.swapaxes(b[k], 0, 1) for b in batches])[:episodes] for k in batches[0]}
    arrays = _hold_after_termination(arrays)
    return Trajectory(goal=arrays.pop("goal", None), **arrays)


class FrameRenderer:
    """Draws recorded states of one model from a fixed camera into ``[H, W, 3]`` uint8 frames.

    Each state is copied into a ``mujoco.MjData`` (``mj_forward``) and drawn with
    ``mujoco.Renderer``, the frame's border green while the episode is successful. Works for
    any task with an ``mj_model`` (``mujoco.MjModel``) whose ``state.data`` is an ``mjx.Data``.
    The goal is drawn where the model has a site named ``"target"`` (the task's goal marker,
    hidden at its XML position) and the goal is a 3-D position, at the goal, with the site's
    radius and colour. Per-episode randomised model fields (object size, friction...) are not
    drawn: the renderer uses the nominal ``mj_model``."""

    def __init__(self, model: mujoco.MjModel, camera: mujoco.MjvCamera, width: int, height: int,
                 goal_marker: bool = True):
        self.model = copy.copy(model)  # private: the offscreen size and the hidden target change
        glob = self.model.vis.global_
        glob.offwidth, glob.offheight = max(glob.offwidth, width), max(glob.offheight, height)
        self.marker = None
        target = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "target")
        if target >= 0:
            size, rgba = self.model.site_size[target].copy(), self.model.site_rgba[target].copy()
            self.model.site_rgba[target, 3] = 0.0
            if goal_marker:
                self.marker = (np.array([size[0], 0.0, 0.0]), np.array([*rgba[:3], 1.0], np.float32))
        self.data = mujoco.MjData(self.model)
        self.camera = camera
        self.renderer = mujoco.Renderer(self.model, height, width)

    def _add_goal(self, goal: np.ndarray) -> None:
        scene = self.renderer.scene
        if self.marker is None or goal.shape != (3,) or scene.ngeom >= scene.maxgeom:
            return
        size, rgba = self.marker
        mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, size,
                            np.asarray(goal, np.float64), np.eye(3).ravel(), rgba)
        scene.ngeom += 1

    def frame(self, traj: Trajectory, episode: int, t: int) -> np.ndarray:
        d = self.data
        d.qpos[:] = traj.qpos[episode, t]
        d.mocap_pos[:] = traj.mocap_pos[episode, t]
        d.mocap_quat[:] = traj.mocap_quat[episode, t]
        mujoco.mj_forward(self.model, d)
        self.renderer.update_scene(d, self.camera)
        if traj.goal is not None:
            self._add_goal(traj.goal[episode, t])
        image = self.renderer.render().copy()
        return draw_border(image, bool(traj.success[episode, t] > 0))

    def episodes(self, traj: Trajectory, every: int = 1) -> np.ndarray:
        """``[N, F, H, W, 3]``: frames 0, every, 2 every... of each episode."""
        ts = range(0, traj.qpos.shape[1], every)
        return np.stack([np.stack([self.frame(traj, i, t) for t in ts]) for i in range(traj.num_episodes)])

    def close(self) -> None:
        self.renderer.close()


def draw_border(image: np.ndarray, success: bool) -> np.ndarray:
    """Paints a frame around ``image`` (in place): green when successful, grey otherwise."""
    b = max(2, min(image.shape[:2]) // 40)
    colour = SUCCESS_RGB if success else FAILURE_RGB
    image[:b], image[-b:], image[:, :b], image[:, -b:] = colour, colour, colour, colour
    return image


def tile(clips: np.ndarray, layout: str = "grid") -> np.ndarray:
    """``[N, F, H, W, 3] -> [F', H', W', 3]``: a near-square grid of episodes playing at once
    (missing tiles black), or the episodes one after another (``"sequence"``)."""
    n, f, h, w, c = clips.shape
    if layout == "sequence":
        return clips.reshape(n * f, h, w, c)
    if layout != "grid":
        raise ValueError(f"layout must be 'grid' or 'sequence', got {layout!r}")
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    padded = np.zeros((rows * cols, f, h, w, c), clips.dtype)
    padded[:n] = clips
    grid = padded.reshape(rows, cols, f, h, w, c).transpose(2, 0, 3, 1, 4, 5)
    return grid.reshape(f, rows * h, cols * w, c)


def check_video_path(path: str | pathlib.Path) -> pathlib.Path:
    path = pathlib.Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"output must end in {' or '.join(VIDEO_SUFFIXES)}, got {str(path)!r}")
    return path


def write_video(frames: np.ndarray, path: str | pathlib.Path, fps: float) -> pathlib.Path:
    """Saves ``[F, H, W, 3]`` uint8 frames as a looping GIF (Pillow, which merges identical
    consecutive frames into one longer frame) or an H.264 MP4 (the ffmpeg of imageio-ffmpeg;
    odd sizes are padded by one black pixel)."""
    path = check_video_path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
    else:
        h, w = frames.shape[1:3]
        _write_mp4(np.pad(frames, ((0, 0), (0, h % 2), (0, w % 2), (0, 0))), path, fps)
    return path


def _write_mp4(frames: np.ndarray, path: pathlib.Path, fps: float) -> None:
    """Pipes raw RGB frames into ffmpeg started with ``posix_spawn``: a forked child of this
    multithreaded process (JAX's) could deadlock, and Python warns on every fork."""
    import imageio_ffmpeg

    exe = imageio_ffmpeg.get_ffmpeg_exe()
    f, h, w = frames.shape[:3]
    args = [exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-r", f"{fps:g}",
            "-i", "-", "-an", "-vcodec", "libx264", "-pix_fmt", "yuv420p", str(path)]
    read, write = os.pipe()
    try:
        pid = os.posix_spawn(exe, args, os.environ, file_actions=[(os.POSIX_SPAWN_DUP2, read, 0),
                                                                  (os.POSIX_SPAWN_CLOSE, write)])
    finally:
        os.close(read)
    try:
        with os.fdopen(write, "wb") as pipe:
            pipe.write(np.ascontiguousarray(frames, np.uint8).tobytes())
    except BrokenPipeError:
        pass  # ffmpeg stopped reading: its exit status below says why
    finally:
        _, status = os.waitpid(pid, 0)
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        raise RuntimeError(f"ffmpeg exited with status {code} writing {path}")
