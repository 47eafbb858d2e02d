"""The OpenGL backend is chosen for headless Linux only when the user chose none."""

from __future__ import annotations

import ctypes.util

from safeil._gl_backend import choose_backend


def test_a_users_choice_and_a_display_are_respected():
    environ = {"MUJOCO_GL": "glfw"}
    assert choose_backend(environ, "linux") is None and environ == {"MUJOCO_GL": "glfw"}
    environ = {"DISPLAY": ":0"}
    assert choose_backend(environ, "linux") is None and "MUJOCO_GL" not in environ
    assert choose_backend({}, "darwin") is None


def test_headless_prefers_egl_then_osmesa(monkeypatch):
    found = {"EGL"}
    monkeypatch.setattr(ctypes.util, "find_library", lambda name: f"lib{name}.so" if name in found else None)
    environ: dict[str, str] = {}
    assert choose_backend(environ, "linux") == "egl" and environ["MUJOCO_GL"] == "egl"
    found = {"OSMesa"}
    environ = {}
    assert choose_backend(environ, "linux") == "osmesa" and environ["MUJOCO_GL"] == "osmesa"
    found = set()
    environ = {}
    assert choose_backend(environ, "linux") is None and environ == {}


def test_a_backend_mujoco_does_not_know_is_one_line_not_a_traceback():
    import os
    import subprocess
    import sys

    environment = {**os.environ, "MUJOCO_GL": "not-a-backend"}
    result = subprocess.run([sys.executable, "-m", "safeil.cli", "envs", "--json"], env=environment,
                            capture_output=True, text=True, timeout=120)  # fmt: skip
    assert result.returncode == 2 and result.stdout == ""
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("safeil envs: error: invalid value for environment variable MUJOCO_GL: not-a-backend")
    assert "unset MUJOCO_GL" in line
