from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from safeil.algos.config import OnPolicyConfig, make_config


def make_tiny_config(algorithm: str = "trpo-lag", **overrides: Any) -> OnPolicyConfig:
    """A few-second configuration on the toy task (epochs of 4 x 100 steps, small networks)."""
    settings: dict[str, Any] = {
        "env_id": "toy",
        "cost_limit": 1.0,
        "steps_per_epoch": 400,
        "num_envs": 4,
        "total_steps": 2400,
        "hidden_sizes": (16, 16),
        "critic_iterations": 5,
        "critic_minibatch_size": 64,
    }
    settings.update(overrides)
    return make_config(algorithm, **settings)


@pytest.fixture
def tiny_config() -> Callable[..., OnPolicyConfig]:
    return make_tiny_config
