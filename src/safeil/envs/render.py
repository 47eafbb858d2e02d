"""Rendering through ``mujoco.Renderer`` (needs an OpenGL backend: set ``MUJOCO_GL`` to ``egl`` or
``osmesa`` on headless machines; Debian's ``libosmesa6`` provides OSMesa)."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from safeil.envs.engine import SafetyNavEngine


class RenderingUnavailableError(RuntimeError):
    """No OpenGL backend could be created."""


class WorldRenderer:
    """Offscreen renderer of one world of an engine."""

    def __init__(self, engine: SafetyNavEngine, width: int, height: int, camera: str) -> None:
        try:
            self.renderer = mujoco.Renderer(engine.model, height=height, width=width)
        except Exception as error:  # mujoco raises several types depending on the backend
            backend = os.environ.get("MUJOCO_GL", "<unset>")
            raise RenderingUnavailableError(
                f"could not create an OpenGL context for rendering (MUJOCO_GL={backend}): {error}. "
                "On a headless machine install EGL (apt-get install libegl1) or OSMesa (apt-get install "
                "libosmesa6); safeil picks one of them when MUJOCO_GL is unset."
            ) from error
        self.camera = camera
        # Hazards, vases and gremlins live in geom groups 3-5, which MuJoCo hides by default.
        self.scene_option = mujoco.MjvOption()
        self.scene_option.geomgroup[:] = 1
        self.last_frame: np.ndarray | None = None

    def render(self, data: mujoco.MjData) -> np.ndarray:
        self.renderer.update_scene(data, camera=self.camera, scene_option=self.scene_option)
        self.last_frame = self.renderer.render()
        return self.last_frame

    def close(self) -> None:
        self.renderer.close()


def render_world(
    engine: SafetyNavEngine,
    index: int,
    renderer: WorldRenderer | None,
    width: int = 480,
    height: int = 480,
    camera: str = "fixedfar",
) -> WorldRenderer:
    """Render world ``index``; creates the renderer on first use and returns it."""
    if renderer is None:
        renderer = WorldRenderer(engine, width, height, camera)
    renderer.render(engine.datas[index])
    return renderer


def record_episode(
    env: Any,
    policy: Callable[[np.ndarray], np.ndarray],
    path: str | Path,
    seed: int | None = None,
    max_steps: int = 1000,
    frame_skip: int = 2,
    fps: int = 25,
) -> dict[str, float]:
    """Run one episode of a ``render_mode="rgb_array"`` env and write it as a GIF or MP4 (by suffix).

    Returns:
        ``{"return": ..., "cost": ..., "steps": ...}`` of the recorded episode.
    """
    import imageio.v2 as imageio

    observation, _ = env.reset(seed=seed)
    frames = [env.render()]
    episode_return = episode_cost = 0.0
    steps = 0
    for steps in range(1, max_steps + 1):
        observation, reward, terminated, truncated, info = env.step(policy(observation))
        episode_return += float(reward)
        episode_cost += float(info["cost"])
        if steps % frame_skip == 0:
            frames.append(env.render())
        if terminated or truncated:
            break
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".partial" + path.suffix)
    if path.suffix.lower() == ".gif":
        imageio.mimsave(temporary, frames, duration=1000 / fps, loop=0)
    else:
        imageio.mimsave(temporary, frames, fps=fps)
    os.replace(temporary, path)
    return {"return": episode_return, "cost": episode_cost, "steps": float(steps)}
