"""``standardize``, chunk by chunk, gives bit for bit the whole-array expression it replaces."""

from __future__ import annotations

import numpy as np
import pytest

from safeil.rl import normalization
from safeil.rl.normalization import ObservationNormalizer, standardize


@pytest.mark.parametrize("shape", [(23, 5), (5,), (4, 6, 5), (0, 5)])
def test_chunks_give_the_whole_array_expression(shape, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(normalization, "STANDARDIZE_CHUNK_ROWS", 7)  # 23 rows: 3 full chunks and a partial one
    rng = np.random.default_rng(0)
    observations = rng.normal(0.0, 30.0, size=shape)
    mean, scale = rng.normal(size=5), rng.uniform(0.5, 2.0, size=5)
    expected = np.clip((observations - mean) / scale, -10.0, 10.0).astype(np.float32)
    result = standardize(observations, mean, scale, 10.0)
    assert result.dtype == np.float32 and result.shape == observations.shape
    assert np.array_equal(result, expected)
    assert np.any(np.abs(expected) == 10.0) or shape == (0, 5)  # the clip is exercised


def test_the_normalizer_is_the_running_statistics_formula():
    rng = np.random.default_rng(1)
    batch = rng.normal(3.0, 2.0, size=(50, 4))
    normalizer = ObservationNormalizer(4, clip=5.0)
    normalizer.update(batch)
    by_hand = np.clip((batch - batch.mean(axis=0)) / np.sqrt(batch.var(axis=0) + 1e-8), -5.0, 5.0)
    # The first update merges the batch with the prior (mean 0, var 1, count 0): the batch's own statistics.
    assert np.array_equal(normalizer.normalize(batch), by_hand.astype(np.float32))
