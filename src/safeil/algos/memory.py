"""Refuse, before allocating, a training configuration whose networks or rollout buffers cannot fit in
this machine's memory (a typo such as ``--steps-per-epoch 1000000000`` otherwise ends in a traceback
from the allocator, or in swapping)."""

from __future__ import annotations

import os

from safeil.algos.config import OnPolicyConfig

# Bytes per stored rollout step and observation dimension: the raw float64 observation, its float32
# normalised copy and the float32 normalised final observation (safeil.rl.rollout).
OBSERVATION_BYTES = 8 + 4 + 4
# Per action dimension: the sampled and the environment action (float64 each), plus their log-prob terms.
ACTION_BYTES = 8 + 8 + 8
# Per step: reward, cost, flags, values, advantages and returns of both critics (float64).
STEP_BYTES = 96
# Per network parameter: float32 weight, gradient and Adam's two moments.
PARAMETER_BYTES = 16


def physical_memory_bytes() -> int:
    return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))


def network_parameters(input_dim: int, hidden_sizes: tuple[int, ...], output_dim: int) -> int:
    sizes = [input_dim, *hidden_sizes, output_dim]
    return sum((fan_in + 1) * fan_out for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True))


def training_bytes(config: OnPolicyConfig, observation_dim: int, action_dim: int) -> int:
    """A lower estimate of what one training process holds: three networks and one epoch's rollout."""
    parameters = network_parameters(observation_dim, config.hidden_sizes, action_dim) + 2 * network_parameters(
        observation_dim, config.hidden_sizes, 1
    )
    rollout = config.steps_per_epoch * (observation_dim * OBSERVATION_BYTES + action_dim * ACTION_BYTES + STEP_BYTES)
    return parameters * PARAMETER_BYTES + rollout


def check_training_fits(config: OnPolicyConfig, observation_dim: int, action_dim: int) -> None:
    """Raise ``ValueError`` naming the estimate when it exceeds the machine's physical memory."""
    needed, available = training_bytes(config, observation_dim, action_dim), physical_memory_bytes()
    if needed > available:
        raise ValueError(
            f"hidden_sizes {tuple(config.hidden_sizes)} and steps_per_epoch {config.steps_per_epoch} need at least "
            f"{needed / 2**30:.1f} GiB (networks and one epoch's rollout); this machine has {available / 2**30:.1f} GiB"
        )
