"""Rendering through ``mujoco.Renderer`` (needs an OpenGL backend: set ``MUJOCO_GL`` to ``egl`` or
``osmesa`` on headless machines; Debian's ``libosmesa6`` provides OSMesa)."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from safeil._gl_backend import RenderingUnavailableError
from safeil.envs.engine import SafetyNavEngine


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


COST_TINT = np.array([255, 0, 0], dtype=np.float64)
COST_TINT_WEIGHT = 0.35
COST_BORDER_PIXELS = 8
CAPTION_PIXELS = 22


def annotate_frame(frame: np.ndarray, cost_fired: bool, caption: str) -> np.ndarray:
    """A frame with its caption in a bar below it and, on a step whose cost fired, a red tint and border."""
    from PIL import Image, ImageDraw

    image = frame.astype(np.float64)
    if cost_fired:
        image = (1 - COST_TINT_WEIGHT) * image + COST_TINT_WEIGHT * COST_TINT
        border = COST_BORDER_PIXELS
        image[:border], image[-border:], image[:, :border], image[:, -border:] = (
            COST_TINT,
            COST_TINT,
            COST_TINT,
            COST_TINT,
        )
    height, width = frame.shape[:2]
    canvas = Image.new("RGB", (width, height + CAPTION_PIXELS), (20, 20, 20))
    canvas.paste(Image.fromarray(image.astype(np.uint8)), (0, 0))
    ImageDraw.Draw(canvas).text((6, height + 5), caption, fill=(255, 255, 255))
    return np.asarray(canvas)


def _caption(episode: int, step: int, episode_return: float, episode_cost: float) -> str:
    return f"episode {episode + 1}  step {step}  return {episode_return:.2f}  cost {episode_cost:g}"


def _frame(env: Any, annotate: bool, cost_fired: bool, caption: str) -> np.ndarray:
    picture = env.render()
    return annotate_frame(picture, cost_fired, caption) if annotate else picture


def record_episodes(
    env: Any,
    policy: Callable[[np.ndarray], np.ndarray],
    path: str | Path,
    episodes: int = 1,
    seed: int | None = None,
    max_steps: int = 1000,
    frame_skip: int = 2,
    fps: int = 25,
    annotate: bool = True,
) -> list[dict[str, float]]:
    """Run episodes of a ``render_mode="rgb_array"`` env and write them, one after another, as one GIF or
    MP4 (by suffix). With ``annotate``, each frame carries a caption (episode, step, return and cost so
    far) and frames of steps whose cost fired are tinted red with a red border.

    Returns:
        ``{"return": ..., "cost": ..., "steps": ...}`` of each recorded episode.
    """
    import imageio.v2 as imageio

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    frames: list[Any] = []
    results: list[dict[str, float]] = []
    for episode in range(episodes):
        observation, _ = env.reset(seed=None if seed is None else seed + episode)
        episode_return = episode_cost = 0.0
        steps, fired = 0, False
        frames.append(_frame(env, annotate, False, _caption(episode, 0, 0.0, 0.0)))
        for steps in range(1, max_steps + 1):
            observation, reward, terminated, truncated, info = env.step(policy(observation))
            episode_return += float(reward)
            episode_cost += float(info["cost"])
            fired = fired or float(info["cost"]) > 0  # a cost between two kept frames still shows
            if steps % frame_skip == 0 or terminated or truncated:
                frames.append(_frame(env, annotate, fired, _caption(episode, steps, episode_return, episode_cost)))
                fired = False
            if terminated or truncated:
                break
        results.append({"return": episode_return, "cost": episode_cost, "steps": float(steps)})
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".partial" + path.suffix)
    try:
        if path.suffix.lower() == ".gif":
            imageio.mimsave(temporary, frames, duration=1000 / fps, loop=0)
        else:
            imageio.mimsave(temporary, frames, fps=fps, macro_block_size=1)
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)
    return results


def record_episode(
    env: Any,
    policy: Callable[[np.ndarray], np.ndarray],
    path: str | Path,
    seed: int | None = None,
    max_steps: int = 1000,
    frame_skip: int = 2,
    fps: int = 25,
) -> dict[str, float]:
    """One episode, without annotations (see :func:`record_episodes`)."""
    return record_episodes(env, policy, path, 1, seed, max_steps, frame_skip, fps, annotate=False)[0]
