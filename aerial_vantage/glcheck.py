"""Is the OpenGL library of a headless ``MUJOCO_GL`` backend installed? Asked before MuJoCo
renders, so that a missing one is one line naming the variable and the package, not
PyOpenGL's ``NullFunctionError`` from deep inside the first frame. Imports no MuJoCo."""

from __future__ import annotations

import ctypes.util

GL_LIBRARIES = {"osmesa": "OSMesa", "egl": "EGL"}
"""Headless backend -> the shared library it loads (``libOSMesa``, ``libEGL``)."""
GL_PACKAGES = {"osmesa": "libosmesa6", "egl": "libegl1 libegl-mesa0"}
"""Headless backend -> the Debian/Ubuntu packages that provide its library."""


def missing_gl_library(backend: str) -> str | None:
    """For a headless ``backend`` whose library is not installed, the one-line message that
    names ``MUJOCO_GL`` and the package to install; else None."""
    backend = backend.strip().lower()
    library = GL_LIBRARIES.get(backend)
    if library is None or ctypes.util.find_library(library):
        return None
    other = "egl" if backend == "osmesa" else "osmesa"
    return (
        f"MUJOCO_GL={backend} needs lib{library}, which is not installed: install it "
        f"(Debian/Ubuntu: apt-get install -y {GL_PACKAGES[backend]}) or set MUJOCO_GL={other}"
    )
