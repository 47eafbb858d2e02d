"""Pick MuJoCo's OpenGL backend for offscreen rendering on a headless Linux machine.

MuJoCo reads ``MUJOCO_GL`` once, when it is first imported, and with it unset it wants a display
(GLFW). Where none is set and there is no display, safeil sets ``MUJOCO_GL`` to ``egl`` when an EGL
library is installed, else ``osmesa`` when OSMesa is; rendering then names what to install if neither
is. A value the user set is never changed.
"""

from __future__ import annotations

import ctypes.util
import os
import sys

BACKENDS = (("egl", "EGL"), ("osmesa", "OSMesa"))


class RenderingUnavailableError(RuntimeError):
    """No OpenGL backend could be created (defined here, beside the choice, so that importing it needs no
    MuJoCo)."""


def choose_backend(environ: dict[str, str] | os._Environ[str] = os.environ, platform: str = sys.platform) -> str | None:
    """Set ``environ["MUJOCO_GL"]`` as described above; return the backend chosen, or None."""
    if "MUJOCO_GL" in environ or platform != "linux" or environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"):
        return None
    for backend, library in BACKENDS:
        if ctypes.util.find_library(library):
            environ["MUJOCO_GL"] = backend
            return backend
    return None
