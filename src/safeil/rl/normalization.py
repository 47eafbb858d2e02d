"""Running observation normalisation, saved with the policy so that evaluation and data collection
see observations exactly as the policy was trained on them."""

from __future__ import annotations

import numpy as np
import torch

STANDARDIZE_CHUNK_ROWS = 65_536
"""Rows standardised at a time: the float64 intermediates of a 1.5-million-pair expert set stay a few MB."""


def standardize(observations: np.ndarray, mean: np.ndarray, scale: np.ndarray, clip: float) -> np.ndarray:
    """``clip((observations - mean) / scale, -clip, clip)`` as a new float32 array, computed in float64
    one chunk of rows at a time: the same values as the whole-array expression, without its three
    full-size float64 intermediates."""
    source = np.asarray(observations, dtype=np.float64)
    result = np.empty(source.shape, dtype=np.float32)
    rows, flat_result = source.reshape(-1, source.shape[-1]), result.reshape(-1, source.shape[-1])
    for start in range(0, len(rows), STANDARDIZE_CHUNK_ROWS):
        chunk = slice(start, start + STANDARDIZE_CHUNK_ROWS)
        flat_result[chunk] = np.clip((rows[chunk] - mean) / scale, -clip, clip)
    return result


class ObservationNormalizer:
    """Running mean and variance of observations (parallel Welford / Chan et al. merge).

    ``normalize(x) = clip((x - mean) / sqrt(var + epsilon), -clip, clip)``.

    Args:
        observation_dim: size of one observation.
        clip: absolute bound on normalised values.
        epsilon: added to the variance for numerical safety.
    """

    def __init__(self, observation_dim: int, clip: float = 10.0, epsilon: float = 1e-8) -> None:
        self.mean = np.zeros(observation_dim, dtype=np.float64)
        self.var = np.ones(observation_dim, dtype=np.float64)
        self.count = 0.0
        self.clip = float(clip)
        self.epsilon = float(epsilon)

    def update(self, observations: np.ndarray) -> None:
        """Fold a batch ``[B, D]`` into the running statistics."""
        batch = np.asarray(observations, dtype=np.float64).reshape(-1, self.mean.shape[0])
        batch_count = float(batch.shape[0])
        if batch_count == 0:
            return
        batch_mean = batch.mean(axis=0)
        batch_var = batch.var(axis=0)
        total = self.count + batch_count
        delta = batch_mean - self.mean
        new_mean = self.mean + delta * (batch_count / total)
        merged_m2 = self.var * self.count + batch_var * batch_count + delta**2 * (self.count * batch_count / total)
        self.mean = new_mean
        self.var = merged_m2 / total
        self.count = total

    def normalize(self, observations: np.ndarray) -> np.ndarray:
        """Normalised float32 copy of ``observations [..., D]``."""
        return standardize(observations, self.mean, np.sqrt(self.var + self.epsilon), self.clip)

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {
            "mean": torch.from_numpy(self.mean.copy()),
            "var": torch.from_numpy(self.var.copy()),
            "count": torch.tensor(self.count, dtype=torch.float64),
            "clip": torch.tensor(self.clip, dtype=torch.float64),
            "epsilon": torch.tensor(self.epsilon, dtype=torch.float64),
        }

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        if state["mean"].shape != self.mean.shape:
            raise ValueError(
                f"normalizer observation_dim mismatch: checkpoint has {tuple(state['mean'].shape)}, "
                f"expected {self.mean.shape}"
            )
        self.mean = state["mean"].numpy().astype(np.float64).copy()
        self.var = state["var"].numpy().astype(np.float64).copy()
        self.count = float(state["count"])
        self.clip = float(state["clip"])
        self.epsilon = float(state["epsilon"])
