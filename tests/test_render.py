"""Rendering (headless EGL, in subprocesses: mujoco binds its GL backend at first import) and
the plot helpers."""

import ctypes.util
import os
import subprocess
import sys
import warnings

import jax
import numpy as np
import pytest

from rpl_jax import plots

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EGL_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri"


def _run(args, mujoco_gl="egl", timeout=240):
    env = dict(os.environ, MUJOCO_GL=mujoco_gl, JAX_PLATFORMS="cpu",
               PYTHONPATH=os.pathsep.join([ROOT, os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture
def egl():
    if ctypes.util.find_library("EGL") is None:
        pytest.skip(f"libEGL not found: apt-get install -y {EGL_PACKAGES}")


def test_render_cli_writes_tiled_gif(egl, tmp_path):
    from PIL import Image

    out = tmp_path / "push.gif"
    proc = _run(["-m", "rpl_jax", "render", "--env", "FetchPush", "--controller", "imperfect", "--episodes", "2",
                 "--steps", "8", "--width", "160", "--height", "120", "--out", str(out)])
    assert proc.returncode == 0, proc.stderr[-2000:]
    with Image.open(out) as gif:
        assert gif.n_frames == 9  # the reset state + 8 steps, both episodes side by side
        assert gif.size == (320, 120)
        frames = []
        for i in (0, 8):
            gif.seek(i)
            frames.append(np.asarray(gif.convert("RGB"), np.int16))
    assert frames[0].std() > 10  # a scene, not a blank image
    assert np.abs(frames[1] - frames[0]).max() > 50  # the gripper moved


# Draws one FetchPush state with and without the goal marker, failing then succeeding.
_MARKER_SCRIPT = """
import sys, numpy as np, envs
from rpl_jax import render
m = envs.make("FetchPush").mj_model
nq, nm = m.nq, m.nmocap
goal = np.array([1.25, 0.70, 0.425])
traj = render.Trajectory(
    qpos=np.tile(m.qpos0, (1, 2, 1)), mocap_pos=np.zeros((1, 2, nm, 3)), mocap_quat=np.zeros((1, 2, nm, 4)),
    goal=np.tile(goal, (1, 2, 1)), success=np.array([[0.0, 1.0]]))
cam = render.camera_for("FetchPush", m)
out = {}
for marker in (True, False):
    r = render.FrameRenderer(m, cam, 160, 120, goal_marker=marker)
    out[marker] = r.episodes(traj)[0]
    r.close()
np.savez(sys.argv[1], marked=out[True], plain=out[False])
"""


def _red(image):
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return (r > 150) & (g < 80) & (b < 80)


def test_goal_marker_and_success_border(egl, tmp_path):
    from rpl_jax.render import FAILURE_RGB, SUCCESS_RGB

    path = tmp_path / "frames.npz"
    proc = _run(["-c", _MARKER_SCRIPT, str(path)])
    assert proc.returncode == 0, proc.stderr[-2000:]
    frames = np.load(path)
    marked, plain = frames["marked"], frames["plain"]
    assert marked.shape == (2, 120, 160, 3)
    assert _red(plain[0]).sum() == 0  # the XML's own target site is hidden
    red = np.argwhere(_red(marked[0]))
    assert len(red) >= 6
    assert np.ptp(red, axis=0).max() < 12  # one compact blob, the goal sphere
    assert tuple(marked[0, 0, 80]) == FAILURE_RGB
    assert tuple(marked[1, 0, 80]) == SUCCESS_RGB


def test_missing_gl_backend_names_the_packages(tmp_path):
    proc = _run(["-m", "rpl_jax", "render", "--env", "FetchPush", "--out", str(tmp_path / "x.gif")],
                mujoco_gl="no-such-backend", timeout=120)
    assert proc.returncode == 2
    assert "MUJOCO_GL='no-such-backend'" in proc.stderr and EGL_PACKAGES in proc.stderr
    assert not (tmp_path / "x.gif").exists()


def test_render_needs_a_task_or_a_policy(monkeypatch, capsys):
    from rpl_jax.commands.main import main

    monkeypatch.setenv("MUJOCO_GL", "egl")  # run_render would set it in this process
    assert main(["render", "--out", "x.gif"]) == 2
    assert "give --env NAME" in capsys.readouterr().err


def test_policy_dir_without_export_fails_before_compiling(egl, tmp_path):
    proc = _run(["-m", "rpl_jax", "render", "--policy", str(tmp_path), "--out", str(tmp_path / "x.gif")], timeout=120)
    assert proc.returncode == 2
    assert "no exported policy" in proc.stderr and "Traceback" not in proc.stderr


def test_tile_grid_and_sequence():
    from rpl_jax.render import tile

    clips = np.arange(3 * 2 * 1 * 1 * 3, dtype=np.uint8).reshape(3, 2, 1, 1, 3)
    grid = tile(clips)
    assert grid.shape == (2, 2, 2, 3)
    np.testing.assert_array_equal(grid[1, 1, 0], clips[2, 1, 0, 0])  # episode 2: row 1, col 0
    np.testing.assert_array_equal(grid[:, 1, 1], 0)  # the missing fourth tile is black
    seq = tile(clips, "sequence")
    assert seq.shape == (6, 1, 1, 3)
    np.testing.assert_array_equal(seq[2], clips[1, 0])


def test_frames_after_termination_repeat_the_terminal_frame():
    from rpl_jax.render import _hold_after_termination

    done = np.array([[0, 0, 1, 0, 1], [0, 0, 0, 0, 0]], np.float32)
    qpos = np.arange(10, dtype=np.float32).reshape(2, 5, 1)
    held = _hold_after_termination({"done": done, "qpos": qpos})
    np.testing.assert_array_equal(held["qpos"][0, :, 0], [0, 1, 2, 2, 2])
    np.testing.assert_array_equal(held["qpos"][1, :, 0], [5, 6, 7, 8, 9])


def test_write_mp4(tmp_path):
    import imageio.v2 as imageio

    from rpl_jax.render import write_video

    frames = np.random.default_rng(0).integers(0, 255, (6, 31, 40, 3), dtype=np.uint8)
    jax.block_until_ready(jax.numpy.ones(3) * 2)  # JAX's threads are up, as in `rpl-jax render`
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        path = write_video(frames, tmp_path / "clip.mp4", fps=25)
    assert not [w for w in caught if "fork" in str(w.message)]  # ffmpeg is spawned, not forked
    reader = imageio.get_reader(path)
    got = [f for f in reader]
    reader.close()
    assert len(got) == 6 and got[0].shape == (32, 40, 3)  # odd height padded for H.264


def test_median_stderr():
    y = np.array([[0.0, 1.0], [1.0, 1.0], [5.0, 1.0]])
    med, err = plots.median_stderr(y)
    np.testing.assert_allclose(med, [1.0, 1.0])
    np.testing.assert_allclose(err, [np.std([0, 1, 5], ddof=1) / np.sqrt(3), 0.0])


def _write_metrics(path, seeds, epochs):
    rows = ["seed,wall_s,critic_loss,env_steps,epoch,eval_success,q_mean"]
    for e in range(epochs):
        for s in seeds:  # `train` writes one row per seed per epoch
            rows.append(f"{s},{0.5 * (e + 1)},{1.0 / (e + 1)},{(e + 1) * 1000.0},{e},{min(1.0, 0.1 * e + 0.01 * s)},{-e}")
    path.write_text("\n".join(rows) + "\n")


def _assert_figures(paths, text):
    assert [p.suffix for p in paths] == [".png", ".svg"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and paths[0].stat().st_size > 10_000
    svg = paths[1].read_text()
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg and len(svg) > 10_000
    assert text in svg  # labels are kept as text in the SVG


def test_success_plot_from_train_csvs(tmp_path):
    _write_metrics(tmp_path / "rpl.csv", seeds=[0, 1, 2], epochs=6)
    _write_metrics(tmp_path / "scratch.csv", seeds=[0, 1], epochs=6)
    curves = plots.curves_from_csvs({"RPL": tmp_path / "rpl.csv", "scratch": tmp_path / "scratch.csv"}, "eval_success")
    x, y = curves["RPL"]
    np.testing.assert_allclose(x, np.arange(1, 7) * 1000.0)
    assert y.shape == (3, 6)
    np.testing.assert_allclose(y[:, 2], [0.2, 0.21, 0.22])
    paths = plots.plot_success(curves, tmp_path / "fig" / "push_success", controllers={"controller": 0.8})
    _assert_figures(paths, "controller")


def test_success_against_env_steps_and_wall_clock(tmp_path):
    _write_metrics(tmp_path / "rpl.csv", seeds=[0, 1, 2], epochs=6)
    labels = {"RPL": tmp_path / "rpl.csv"}
    by_wall = plots.curves_from_csvs(labels, "eval_success", "wall_s")
    np.testing.assert_allclose(by_wall["RPL"][0], np.cumsum(np.arange(1, 7) * 0.5))  # each epoch's duration, summed
    panels = {plots.X_LABELS[x]: plots.curves_from_csvs(labels, "eval_success", x) for x in ("env_steps", "wall_s")}
    paths = plots.plot_panels(panels, tmp_path / "both", ylabel="success rate", ylim=plots.SUCCESS_YLIM)
    _assert_figures(paths, "wall-clock (s)")
    assert "env steps" in paths[1].read_text()
    with pytest.raises(ValueError, match="no panels"):
        plots.plot_panels({}, tmp_path / "none", ylabel="success rate")


def test_metric_and_tracking_error_plots(tmp_path):
    _write_metrics(tmp_path / "m.csv", seeds=[0, 1], epochs=5)
    curves = plots.curves_from_csvs({"DDPG": tmp_path / "m.csv"}, "critic_loss")
    _assert_figures(plots.plot_curves(curves, tmp_path / "loss.png", ylabel="critic loss", logy=True), "critic loss")
    t = np.linspace(0, 10, 50)
    rng = np.random.default_rng(0)
    errors = {"position control": (25 * (1 - np.exp(-t)), 80 * (1 - np.exp(-t))),
              "RL-assisted": (rng.uniform(0, 10, (4, 50)), rng.uniform(0, 10, (4, 50)))}
    _assert_figures(plots.plot_tracking_errors(t, errors, tmp_path / "pusher_errors"), "rotation error")


def test_seed_curve_names_missing_column(tmp_path):
    _write_metrics(tmp_path / "m.csv", seeds=[0], epochs=2)
    with pytest.raises(ValueError, match="no column 'eval_return'"):
        plots.seed_curve(plots.read_metrics(tmp_path / "m.csv"), "eval_return")


def test_run_labels_tell_same_named_run_directories_apart(tmp_path):
    # Two run directories both called "run" must not collapse into one legend entry (and one curve).
    a, b = tmp_path / "push_rpl" / "run", tmp_path / "push_scratch" / "run"
    assert plots.run_labels([str(a), str(b)]) == ["push_rpl/run", "push_scratch/run"]
    assert plots.run_labels([str(a), str(tmp_path / "other")]) == ["run", "other"]
    assert plots.run_labels([str(a) + "/", str(a)]) == [str(a) + "/", str(a)]  # the same dir twice
