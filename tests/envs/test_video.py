"""Videos: an MP4 of annotated frames, with the cost marker exactly on the frames whose steps cost."""

from __future__ import annotations

import gymnasium as gym
import imageio.v3 as iio
import numpy as np
import pytest

import safeil  # noqa: F401
from safeil.envs.render import CAPTION_PIXELS, COST_BORDER_PIXELS, RenderingUnavailableError, record_episodes

SIZE, STEPS, FRAME_SKIP = 96, 60, 2


def forward(observation: np.ndarray) -> np.ndarray:
    return np.array([1.0, 0.0])  # drives seed 0's Point into a hazard (tests/data/test_data_collect.py)


def costs_per_step(seed: int) -> list[float]:
    env = gym.make("safeil/PointGoal1-v0", max_episode_steps=STEPS)
    observation, _ = env.reset(seed=seed)
    costs = []
    for _ in range(STEPS):
        observation, _, terminated, truncated, info = env.step(forward(observation))
        costs.append(info["cost"])
    env.close()
    return costs


def is_red(pixel: np.ndarray) -> bool:
    return bool(pixel[0] > 170 and pixel[1] < 90 and pixel[2] < 90)


def test_mp4_frames_size_and_cost_marker(tmp_path):
    env = gym.make("safeil/PointGoal1-v0", render_mode="rgb_array", width=SIZE, height=SIZE, max_episode_steps=STEPS)
    try:
        results = record_episodes(env, forward, tmp_path / "clip.mp4", seed=0, frame_skip=FRAME_SKIP, fps=10)
    except RenderingUnavailableError as error:
        pytest.skip(f"no OpenGL backend for mujoco.Renderer: {error}")
    finally:
        env.close()
    costs = costs_per_step(0)
    assert results == [{"return": pytest.approx(results[0]["return"]), "cost": sum(costs), "steps": float(STEPS)}]
    assert sum(costs) > 0 and sum(costs) < STEPS  # both kinds of frame occur
    frames = np.stack(list(iio.imiter(tmp_path / "clip.mp4")))
    assert frames.shape == (1 + STEPS // FRAME_SKIP, SIZE + CAPTION_PIXELS, SIZE, 3)
    assert 0 < (tmp_path / "clip.mp4").stat().st_size < 2_000_000
    for index in range(1, len(frames)):
        fired = any(costs[step] > 0 for step in range(FRAME_SKIP * (index - 1), FRAME_SKIP * index))
        border = frames[index, COST_BORDER_PIXELS // 2, SIZE // 2]  # the middle of the top border
        assert is_red(border) == fired, f"frame {index}: cost fired {fired}, border pixel {border}"


def test_renderer_set_up_is_safe_to_repeat_in_one_process(tmp_path):
    """Three renderers one after another, and two alive at once, each drawing the same first frame."""
    frames = []
    for _ in range(3):
        env = gym.make("safeil/PointGoal1-v0", render_mode="rgb_array", width=SIZE, height=SIZE)
        env.reset(seed=0)
        try:
            frames.append(env.render())
        except RenderingUnavailableError as error:
            pytest.skip(f"no OpenGL backend for mujoco.Renderer: {error}")
        finally:
            env.close()
    first, second = (gym.make("safeil/PointGoal1-v0", render_mode="rgb_array", width=SIZE, height=SIZE) for _ in "ab")
    first.reset(seed=0)
    second.reset(seed=0)
    frames += [first.render(), second.render()]
    first.close()
    second.close()
    assert all(np.array_equal(frame, frames[0]) for frame in frames[1:])
    assert frames[0].std() > 0
