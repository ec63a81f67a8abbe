"""Videos of episodes: chase-camera frames from MuJoCo's offscreen renderer, written with
imageio (``.mp4`` through ffmpeg/libx264, ``.gif`` through pillow).

One frame per control step, at ``fps = 1 / dt`` (real time), seen by a chase camera behind
the tracker and turned towards the target (``follow`` in :mod:`aerial_vantage.sim.render`),
with a heads-up strip: world,
tracker, step, time, the tracker's command speed and the ground-truth visibility (green
visible, red lost; the colours of the recordings). GIFs are written at half size, and
pillow merges identical consecutive frames into one longer frame, so a GIF's frame count
can be below the step count while its total duration is exact.

The GL backend is fixed when ``mujoco`` is first imported, so :func:`prepare_offscreen` must
run before anything imports mujoco (the CLI calls it first thing when ``--video`` is given).
This module does not import mujoco at import time.
"""

from __future__ import annotations

import ctypes.util
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.argtypes import output_path
from aerial_vantage.errors import UserError
from aerial_vantage.glcheck import missing_gl_library
from aerial_vantage.recording import paths as P

VIDEO_SUFFIXES = (".mp4", ".gif")
VIDEO_SIZE = (640, 360)
"""Frame size (width, height) in pixels of ``.mp4`` videos."""
GIF_SCALE = 2
"""GIF frames are VIDEO_SIZE divided by this."""
HUD_HEIGHT = 22
"""Height (pixels) of the heads-up strip at the top of each frame."""
GL_BACKENDS = ("osmesa", "egl")
"""Headless backends in order of preference (osmesa was the faster on llvmpipe)."""
_GL_LIBRARY = {"osmesa": "OSMesa", "egl": "EGL"}


def select_gl_backend(environ: Mapping[str, str] | None = None) -> str:
    """The headless GL backend to use: ``MUJOCO_GL`` if set, else the first of
    :data:`GL_BACKENDS` whose library is installed.

    Raises
    ------
    UserError
        No backend available, or ``MUJOCO_GL`` names a headless backend whose library is not
        installed; the message names the fix.
    """
    env = os.environ if environ is None else environ
    chosen = env.get("MUJOCO_GL", "").strip().lower()
    if chosen:
        if chosen not in (*GL_BACKENDS, "glfw", "glx"):
            raise UserError(
                f"--video: MUJOCO_GL={chosen!r} is not a backend; use osmesa or egl (headless)"
            )
        missing = missing_gl_library(chosen)
        if missing is not None:
            raise UserError(f"--video: {missing}")
        return chosen
    for backend in GL_BACKENDS:
        if ctypes.util.find_library(_GL_LIBRARY[backend]):
            return backend
    raise UserError(
        "--video: no headless OpenGL library found (looked for libOSMesa and libEGL); install "
        "OSMesa (Debian/Ubuntu: apt-get install -y libosmesa6) or Mesa's EGL (libegl1 libegl-mesa0)"
    )


def prepare_offscreen() -> str:
    """Set ``MUJOCO_GL`` (and PyOpenGL's platform) for headless rendering, before mujoco
    is imported; return the backend.

    Raises
    ------
    UserError
        No backend, or mujoco was already imported without ``MUJOCO_GL``.
    """
    backend = select_gl_backend()
    if "mujoco" in sys.modules and not os.environ.get("MUJOCO_GL"):
        raise UserError(
            "--video: mujoco was imported before the GL backend was chosen; set it yourself, "
            f"e.g. MUJOCO_GL={backend}"
        )
    os.environ["MUJOCO_GL"] = backend
    if backend in ("osmesa", "egl"):
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


def check_video_path(path: str | Path) -> Path:
    """The output path, checked before a long run: a ``.mp4`` or ``.gif`` file in an
    existing directory."""
    return output_path(str(path), "--video", VIDEO_SUFFIXES)


def prepare_video(path: str | Path) -> Path:
    """Check the ``--video`` path and choose the GL backend; call before importing mujoco."""
    p = check_video_path(path)
    prepare_offscreen()
    return p


def hud(frame: NDArray[np.uint8], text: str, visible: bool) -> NDArray[np.uint8]:
    """The frame with a heads-up strip: ``text`` on a dark band whose left block is green
    (target visible) or red (lost).

    Parameters
    ----------
    frame : (H, W, 3) uint8
    text : str
    visible : bool

    Returns
    -------
    (H, W, 3) uint8
        A new array; ``frame`` is not modified.
    """
    from PIL import Image, ImageDraw, ImageFont

    frame = np.asarray(frame)
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise ValueError(f"frame must be (H, W, 3) uint8, got {frame.shape} {frame.dtype}")
    out = frame.copy()
    h = min(HUD_HEIGHT, out.shape[0])
    # Darken the strip rather than hide the scene under it.
    out[:h] = (out[:h].astype(np.uint16) * 2 // 7).astype(np.uint8)
    out[:h, :h] = P.COLOR_VISIBLE if visible else P.COLOR_LOST
    img = Image.fromarray(out)
    draw = ImageDraw.Draw(img)
    draw.text(
        (h + 6, 3), text, fill=(240, 240, 240), font=ImageFont.load_default(size=max(8, h - 8))
    )
    return np.asarray(img)


class VideoRecorder:
    """A frame observer of :func:`~aerial_vantage.experiment.episode.run_episode` that writes
    a video: call it with the Simulation after every step, then :meth:`close`.

    Parameters
    ----------
    path : str or Path
        ``.mp4`` or ``.gif``.
    label : str
        Shown in the heads-up strip (e.g. ``"urban_blocks / vantage"``).
    camera : str
        ``"follow"`` (default: behind the tracker, towards the target) or a model camera
        (``"chase"``, ``"overview"``).
    size : (int, int)
        (width, height) of mp4 frames; GIFs use half.
    fps : float, optional
        Frames per second (default ``1 / dt``: real time).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        label: str = "",
        camera: str = "follow",
        size: tuple[int, int] = VIDEO_SIZE,
        fps: float | None = None,
    ) -> None:
        self.path = check_video_path(path)
        self.gif = self.path.suffix.lower() == ".gif"
        w, h = size
        self.size = (w // GIF_SCALE, h // GIF_SCALE) if self.gif else (int(w), int(h))
        self.label = label
        self.camera = camera
        self.fps = fps
        self.frames = 0
        """Frames written so far."""
        self._renderer: Any = None
        self._writer: Any = None

    def __call__(self, sim: Any) -> None:
        """Render the simulation's current state and append it."""
        if self._renderer is None:
            self._open(sim)
        frame = self._renderer.frame()
        speed = float(np.linalg.norm(sim.tracker_command))
        text = f"{self.label}  step {self.frames}  t = {sim.time:5.1f} s  |v| = {speed:4.2f} m/s"
        visible = bool(sim.target_visible())
        text += "  target visible" if visible else "  target LOST"
        frame = hud(frame, text, visible)
        if self.gif:
            self._writer.write(frame, duration=self._duration_ms, loop=0)
        else:
            self._writer.append_data(frame)
        self.frames += 1

    def _open(self, sim: Any) -> None:
        import imageio
        import imageio.v3 as iio

        from aerial_vantage.sim.render import Renderer

        fps = float(self.fps) if self.fps else 1.0 / float(sim.dt)
        self._renderer = Renderer(sim, *self.size, camera=self.camera)
        if self.gif:
            # GIF durations are stored in 10 ms units.
            self._duration_ms = int(round(100.0 / fps)) * 10
            self._writer = iio.imopen(self.path, "w", plugin="pillow")
        else:
            self._writer = imageio.get_writer(
                self.path,
                format="FFMPEG",
                fps=fps,
                codec="libx264",
                quality=7,
                macro_block_size=8,
                ffmpeg_log_level="error",
            )

    def close(self) -> int:
        """Finish the file and free the GL context; return the number of frames."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        return self.frames

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
