"""Gymnasium's environment checker on all 27 ids, and rendering (or its documented error)."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import safeil  # noqa: F401
import safeil.envs
from safeil.envs.render import RenderingUnavailableError

# The observation space is unbounded on purpose (velocimeters, accelerometer), as in the reference; these two
# warnings say only that. Any other warning of the checker fails the test.
UNBOUNDED_BOX = r"A Box observation space (maximum|minimum) value is -?infinity"


@pytest.mark.parametrize("env_id", safeil.envs.task_ids())
def test_check_env(env_id):
    env = gym.make(f"safeil/{env_id}")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=f".*{UNBOUNDED_BOX}", category=UserWarning)
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_render_rgb_array_or_documented_error():
    env = gym.make("safeil/PointGoal1-v0", render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    try:
        frame = env.render()
    except RenderingUnavailableError as error:
        assert "MUJOCO_GL" in str(error)
        env.close()
        pytest.skip(f"no OpenGL backend for mujoco.Renderer (set MUJOCO_GL=egl or osmesa): {error}")
    assert isinstance(frame, np.ndarray)
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8
    assert frame.std() > 0  # not a blank image
    env.close()


def test_no_render_mode_renders_nothing():
    env = gym.make("safeil/PointGoal1-v0")
    env.reset(seed=0)
    assert env.render() is None
    env.close()
