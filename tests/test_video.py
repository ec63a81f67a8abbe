"""Videos from the command line, as a user makes them (subprocesses: the GL backend must be
chosen before mujoco is imported): frame count, size, not blank, the trajectory unchanged,
and clear errors without a GL backend."""

from __future__ import annotations

import csv
import os
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pytest
from PIL import Image

from aerial_vantage.errors import UserError
from aerial_vantage.recording import paths as P
from aerial_vantage.recording import video
from aerial_vantage.recording.video import HUD_HEIGHT, hud, select_gl_backend


def cli(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "aerial_vantage", *args],
        capture_output=True,
        text=True,
        timeout=300,
        env=env or dict(os.environ),
    )


def trajectory(path) -> list[dict]:
    """The per-step records without the wall-clock columns."""
    with open(path, newline="") as fh:
        return [
            {k: v for k, v in row.items() if not k.endswith("_ms")} for row in csv.DictReader(fh)
        ]


@pytest.fixture(scope="module")
def mp4(tmp_path_factory):
    d = tmp_path_factory.mktemp("video")
    out, with_video, without = d / "run.mp4", d / "a.csv", d / "b.csv"
    proc = cli(
        "run",
        "two_buildings",
        "--steps",
        "12",
        "--dynamics",
        "point",
        "--video",
        str(out),
        "--trajectory",
        str(with_video),
        "--quiet",
    )
    assert proc.returncode == 0, proc.stderr
    plain = cli(
        "run",
        "two_buildings",
        "--steps",
        "12",
        "--dynamics",
        "point",
        "--trajectory",
        str(without),
        "--quiet",
    )
    assert plain.returncode == 0, plain.stderr
    return out, with_video, without


def test_mp4_frames(mp4):
    out, _, _ = mp4
    frames = iio.imread(out, plugin="FFMPEG")
    assert frames.shape == (12, 360, 640, 3) and frames.dtype == np.uint8
    assert iio.immeta(out, plugin="FFMPEG")["fps"] == pytest.approx(10.0)  # 1 / dt: real time
    scene = frames[:, HUD_HEIGHT + 2 :].astype(np.float64)
    # Not blank: every frame has structure (sky, ground, buildings, helicopter).
    assert np.all(scene.std(axis=(1, 2, 3)) > 15.0)
    # The camera follows the moving tracker: the first and last frames differ.
    assert np.abs(scene[0] - scene[-1]).mean() > 2.0
    # The heads-up strip's left block shows the ground-truth visibility in its colour.
    block = frames[:, 4 : HUD_HEIGHT - 4, 4 : HUD_HEIGHT - 4].reshape(12, -1, 3).mean(axis=1)
    for colour in block:
        assert min(np.abs(colour - P.COLOR_VISIBLE).max(), np.abs(colour - P.COLOR_LOST).max()) < 40


def test_video_leaves_the_trajectory_unchanged(mp4):
    _, with_video, without = mp4
    a, b = trajectory(with_video), trajectory(without)
    assert len(a) == 12 and a == b


def test_gif(tmp_path):
    out = tmp_path / "run.gif"
    proc = cli(
        "run",
        "two_buildings",
        "--steps",
        "8",
        "--dynamics",
        "point",
        "--video",
        str(out),
        "--quiet",
    )
    assert proc.returncode == 0, proc.stderr
    img = Image.open(out)
    durations = []
    for k in range(img.n_frames):
        img.seek(k)
        durations.append(img.info["duration"])
    # Pillow merges identical consecutive frames, so count the time: 8 steps of 100 ms.
    assert sum(durations) == 800
    assert img.size == (320, 180)
    assert np.asarray(img.convert("RGB")).std() > 15.0


def test_bad_video_paths(tmp_path):
    for arg, words in (
        (str(tmp_path / "x.avi"), ".mp4 or .gif"),
        (str(tmp_path / "no" / "x.mp4"), "does not exist"),
    ):
        proc = cli("run", "two_buildings", "--steps", "2", "--video", arg)
        assert proc.returncode == 2
        assert words in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr


def test_without_a_gl_backend_the_error_says_how_to_fix_it(tmp_path):
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM")
    }
    env["MUJOCO_GL"] = "glfw"  # needs a display, which there is none of here
    proc = cli("run", "two_buildings", "--steps", "2", "--video", str(tmp_path / "x.mp4"), env=env)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("aerial-vantage: error: cannot render offscreen with MUJOCO_GL=glfw")
    assert "apt-get install -y libosmesa6" in last and "MUJOCO_GL=osmesa" in last


def test_the_video_module_does_not_import_mujoco():
    # The GL backend is fixed by the first `import mujoco`: choosing it must come first.
    code = "import sys, aerial_vantage.recording.video; print('mujoco' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "False", proc.stderr


def test_backend_selection(monkeypatch):
    monkeypatch.setattr(video.ctypes.util, "find_library", lambda name: f"lib{name}.so.1")
    assert select_gl_backend({"MUJOCO_GL": "EGL"}) == "egl"
    with pytest.raises(UserError, match="not a backend"):
        select_gl_backend({"MUJOCO_GL": "vulkan"})
    monkeypatch.setattr(
        video.ctypes.util,
        "find_library",
        lambda name: "libOSMesa.so.8" if name == "OSMesa" else None,
    )
    assert select_gl_backend({}) == "osmesa"
    monkeypatch.setattr(video.ctypes.util, "find_library", lambda name: None)
    with pytest.raises(UserError, match="apt-get install -y libosmesa6"):
        select_gl_backend({})


def test_hud_marks_visibility_without_touching_the_frame():
    frame = np.full((100, 200, 3), 120, np.uint8)
    out = hud(frame, "step 3", visible=False)
    assert out.shape == frame.shape and out.dtype == np.uint8
    assert np.all(frame == 120)
    assert tuple(out[2, 2]) == P.COLOR_LOST and tuple(hud(frame, "", True)[2, 2]) == P.COLOR_VISIBLE
    assert out[HUD_HEIGHT:].tolist() == frame[HUD_HEIGHT:].tolist()
    with pytest.raises(ValueError):
        hud(frame[..., 0], "x", True)


def test_a_named_backend_without_its_library_is_one_line(monkeypatch, tmp_path):
    monkeypatch.setattr(video.ctypes.util, "find_library", lambda name: None)
    for backend, package in (("osmesa", "libosmesa6"), ("egl", "libegl1")):
        with pytest.raises(UserError) as err:
            select_gl_backend({"MUJOCO_GL": backend})
        assert f"MUJOCO_GL={backend} needs lib" in str(err.value) and package in str(err.value)
    # End to end, with the library hidden from the lookup as on a machine without it.
    code = (
        "import ctypes.util, sys; ctypes.util.find_library = lambda name: None; "
        "from aerial_vantage.cli import main; sys.exit(main(sys.argv[1:]))"
    )
    out = tmp_path / "x.mp4"
    proc = subprocess.run(
        [sys.executable, "-c", code, "run", "single_wall", "--steps", "2", "--video", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "MUJOCO_GL": "osmesa"},
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith("aerial-vantage: error: --video: MUJOCO_GL=osmesa needs libOSMesa")
    assert "apt-get install -y libosmesa6" in lines[0]
    assert not out.exists()


def test_the_renderer_checks_the_library_before_mujoco_does(monkeypatch):
    from aerial_vantage import glcheck
    from aerial_vantage.sim import Simulation
    from aerial_vantage.sim.render import Renderer
    from aerial_vantage.world.world_file import load_world

    monkeypatch.setattr(glcheck.ctypes.util, "find_library", lambda name: None)
    monkeypatch.setenv("MUJOCO_GL", "egl")
    with pytest.raises(UserError, match="cannot render offscreen: MUJOCO_GL=egl needs libEGL"):
        Renderer(Simulation(load_world("single_wall")), 64, 48)
