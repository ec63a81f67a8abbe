"""Offscreen frames of a simulation with MuJoCo's classic renderer.

Besides the simulation (:mod:`aerial_vantage.sim.simulation`, :mod:`.state`,
:mod:`.stepping`) this is the only module that touches ``MjData``, and only to read it:
:meth:`Renderer.frame` draws the current kinematics (``xpos``/``xmat``) and never calls
``mj_forward``, so recording a video cannot change a trajectory (Simulation's reset and
point-mode steps already run ``mj_forward``, and ``mj_step`` leaves the kinematics of the
step's start, 5 ms behind: invisible).

Headless GL: the backend is fixed when ``mujoco`` is first imported, from ``MUJOCO_GL``
(``osmesa`` with Debian's ``libosmesa6``, or ``egl``); see
:func:`aerial_vantage.recording.video.prepare_offscreen`. The world builder sets the
offscreen buffer to 1280 x 720 and adds the cameras ``chase`` (on the tracker) and
``overview``; :data:`FOLLOW` is a free camera computed here, behind the tracker and turned
towards the target, so that both stay in the frame.
"""

from __future__ import annotations

import os
import warnings

import mujoco
import numpy as np
from numpy.typing import NDArray

from aerial_vantage.errors import UserError
from aerial_vantage.glcheck import missing_gl_library
from aerial_vantage.sim.simulation import Simulation

GL_FIX = (
    "headless rendering needs an OpenGL backend chosen before mujoco is imported: install "
    "OSMesa (Debian/Ubuntu: apt-get install -y libosmesa6) and set MUJOCO_GL=osmesa, or use "
    "MUJOCO_GL=egl with libegl1 and Mesa's EGL driver (libegl-mesa0)"
)
"""The fix printed with every GL failure."""
FOLLOW = "follow"
"""Virtual camera: behind the tracker, looking past it towards the target."""
FOLLOW_DISTANCE = 16.0
"""Distance (m) of the follow camera from its look-at point."""
FOLLOW_ELEVATIONS = (-30.0, -45.0, -60.0, -75.0, -89.0)
"""Elevations (deg, negative: looking down) the follow camera tries in turn: the first
whose line of sight to the look-at point clears the buildings is used, so the camera rises
above roofs rather than staring at a wall."""
FOLLOW_LEAD = 0.35
"""The follow camera looks at tracker + FOLLOW_LEAD * (target - tracker)."""
FOLLOW_SMOOTHING = 0.2
"""Fraction of the bearing change the follow camera turns per frame (steadies the view)."""


class Renderer:
    """RGB frames of a :class:`Simulation` from one of its cameras.

    Parameters
    ----------
    sim : Simulation
        The simulation to draw (read only).
    width, height : int
        Frame size (pixels), at most the model's offscreen buffer (1280 x 720).
    camera : str
        A camera of the model (``"chase"``: fixed offset from the tracker, ``"overview"``) or
        :data:`FOLLOW`.
    shadows : bool
        Shadows cost about 4x the render time with software GL; off by default.

    Raises
    ------
    UserError
        Unknown camera, a frame larger than the offscreen buffer, or no usable GL backend
        (the message names the fix).
    """

    def __init__(
        self,
        sim: Simulation,
        width: int = 640,
        height: int = 360,
        camera: str = "chase",
        shadows: bool = False,
    ) -> None:
        model = sim.model
        names = [model.camera(i).name for i in range(model.ncam)] + [FOLLOW]
        if camera not in names:
            raise UserError(
                f"camera {camera!r} not in the model; expected one of {', '.join(names)}"
            )
        buf_w, buf_h = int(model.vis.global_.offwidth), int(model.vis.global_.offheight)
        if not (0 < width <= buf_w and 0 < height <= buf_h):
            raise UserError(
                f"frame size {width}x{height} must be positive and at most the offscreen buffer "
                f"{buf_w}x{buf_h}"
            )
        self.sim = sim
        self.camera = camera
        self.width = int(width)
        self.height = int(height)
        backend = os.environ.get("MUJOCO_GL", "") or "(unset: glfw, needs a display)"
        missing = missing_gl_library(backend)
        if missing is not None:
            raise UserError(f"cannot render offscreen: {missing}")
        try:
            # GLFW reports a missing display through warnings before failing; the error
            # below says it in one line.
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self._renderer = mujoco.Renderer(model, height=self.height, width=self.width)
        except (ImportError, OSError, RuntimeError, AttributeError, mujoco.FatalError) as err:
            raise UserError(
                f"cannot render offscreen with MUJOCO_GL={backend}: "
                f"{str(err).splitlines()[0] if str(err) else type(err).__name__}; {GL_FIX}"
            ) from None
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(bool(shadows))
        self._closed = False
        self._bearing: float | None = None
        self._elevation: float | None = None

    def follow_camera(self) -> mujoco.MjvCamera:
        """The :data:`FOLLOW` camera for the current state (its bearing is smoothed over
        successive calls)."""
        x = self.sim.body_position("tracker")
        q = self.sim.body_position("target")
        d = q - x
        if np.hypot(d[0], d[1]) > 0.5:
            bearing = float(np.arctan2(d[1], d[0]))
        else:
            bearing = self.sim.heading("tracker") if self._bearing is None else self._bearing
        if self._bearing is None:
            self._bearing = bearing
        else:
            turn = (bearing - self._bearing + np.pi) % (2 * np.pi) - np.pi
            self._bearing += FOLLOW_SMOOTHING * turn
        lookat = x + FOLLOW_LEAD * d
        wanted = FOLLOW_ELEVATIONS[-1]
        for elevation in FOLLOW_ELEVATIONS:
            if self.sim.segment_clear(lookat, self._eye(lookat, self._bearing, elevation)):
                wanted = elevation
                break
        # Rise at once when the view gets blocked, come down gently when it clears.
        if self._elevation is None or wanted < self._elevation:
            self._elevation = wanted
        else:
            self._elevation += FOLLOW_SMOOTHING * (wanted - self._elevation)
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = lookat
        cam.distance = FOLLOW_DISTANCE
        cam.azimuth = float(np.degrees(self._bearing))
        cam.elevation = float(self._elevation)
        return cam

    @staticmethod
    def _eye(
        lookat: NDArray[np.float64], bearing: float, elevation_deg: float
    ) -> NDArray[np.float64]:
        """Position of a free camera looking along (bearing, elevation) at ``lookat``."""
        el = np.radians(elevation_deg)
        forward = np.array([np.cos(el) * np.cos(bearing), np.cos(el) * np.sin(bearing), np.sin(el)])
        return lookat - FOLLOW_DISTANCE * forward

    def frame(self) -> NDArray[np.uint8]:
        """The current state seen from the camera: (height, width, 3) uint8 RGB."""
        if self._closed:
            raise RuntimeError("Renderer.frame() after close()")
        camera = self.follow_camera() if self.camera == FOLLOW else self.camera
        self._renderer.update_scene(self.sim.data, camera=camera)
        return self._renderer.render().copy()

    def close(self) -> None:
        """Free the GL context (idempotent)."""
        if not self._closed:
            self._renderer.close()
            self._closed = True

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
