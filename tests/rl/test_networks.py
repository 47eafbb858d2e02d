"""Networks, Gaussian helpers, the numpy rollout snapshot and observation normalisation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from safeil.rl.networks import (
    GaussianPolicy,
    PolicySnapshot,
    ValueNetwork,
    gaussian_entropy,
    gaussian_kl,
    gaussian_log_prob,
)
from safeil.rl.normalization import ObservationNormalizer
from safeil.rl.policy_step import penalized_advantages


def test_policy_shapes_and_defaults():
    policy = GaussianPolicy(60, 2)
    widths = [m.out_features for m in policy.mean_network if isinstance(m, torch.nn.Linear)]
    assert widths == [256, 256, 2]
    assert all(isinstance(m, torch.nn.Tanh) for m in policy.mean_network if not isinstance(m, torch.nn.Linear))
    mean, log_std = policy(torch.zeros(5, 60))
    assert mean.shape == (5, 2) and log_std.shape == (2,)
    assert ValueNetwork(60)(torch.zeros(5, 60)).shape == (5,)


def test_gaussian_helpers_match_torch_distributions():
    torch.manual_seed(0)
    mean, actions = torch.randn(7, 3), torch.randn(7, 3)
    log_std, new_mean, new_log_std = torch.randn(3), torch.randn(7, 3), torch.randn(3)
    old = torch.distributions.Normal(mean, log_std.exp())
    new = torch.distributions.Normal(new_mean, new_log_std.exp())
    torch.testing.assert_close(gaussian_log_prob(mean, log_std, actions), old.log_prob(actions).sum(-1))
    torch.testing.assert_close(
        gaussian_kl(mean, log_std, new_mean, new_log_std), torch.distributions.kl_divergence(old, new).sum(-1)
    )
    torch.testing.assert_close(gaussian_entropy(log_std), old.entropy()[0].sum())


def test_frozen_parameters_do_not_follow_in_place_updates():
    policy = GaussianPolicy(2, 2, (4,))
    _, old_log_std = policy.frozen(torch.zeros(1, 2))
    with torch.no_grad():
        policy.log_std.add_(1.0)
    assert not torch.equal(old_log_std, policy.log_std)


def test_policy_snapshot_matches_module_forward():
    torch.manual_seed(0)
    policy = GaussianPolicy(10, 3, (32, 32))
    with torch.no_grad():
        for parameter in policy.parameters():
            parameter.add_(0.1 * torch.randn_like(parameter))
    observations = np.random.default_rng(0).normal(size=(20, 10)).astype(np.float32)
    snapshot = PolicySnapshot(policy)
    expected = policy(torch.from_numpy(observations))[0].detach().numpy()
    np.testing.assert_allclose(snapshot.mean(observations), expected, rtol=1e-5, atol=1e-6)
    samples = snapshot.sample(np.repeat(observations[:1], 20000, axis=0), np.random.default_rng(1))
    np.testing.assert_allclose(samples.std(axis=0), np.exp(policy.log_std.detach().numpy()), rtol=0.03)


def test_normalizer_matches_statistics_of_all_batches():
    rng = np.random.default_rng(0)
    batches = [rng.normal(loc=3.0, scale=2.0, size=(n, 4)) for n in (1, 7, 100, 33)]
    normalizer = ObservationNormalizer(4)
    for batch in batches:
        normalizer.update(batch)
    everything = np.concatenate(batches)
    np.testing.assert_allclose(normalizer.mean, everything.mean(axis=0))
    np.testing.assert_allclose(normalizer.var, everything.var(axis=0))
    normalized = normalizer.normalize(everything)
    assert normalized.dtype == np.float32
    np.testing.assert_allclose(normalized.mean(axis=0), 0.0, atol=1e-5)
    restored = ObservationNormalizer(4)
    restored.load_state_dict(normalizer.state_dict())
    np.testing.assert_array_equal(restored.normalize(everything), normalized)
    with pytest.raises(ValueError, match="observation_dim mismatch"):
        ObservationNormalizer(5).load_state_dict(normalizer.state_dict())


def test_normalizer_clips():
    normalizer = ObservationNormalizer(1, clip=2.0)
    normalizer.update(np.array([[0.0], [1.0]]))
    assert normalizer.normalize(np.array([[100.0]]))[0, 0] == 2.0


def test_penalized_advantages_eq_18():
    reward, cost = np.array([1.0, 2.0]), np.array([3.0, -1.0])
    np.testing.assert_allclose(penalized_advantages(reward, cost, 0.0), reward)
    np.testing.assert_allclose(penalized_advantages(reward, cost, 1.0), [(1 - 3) / 2, (2 + 1) / 2])
    np.testing.assert_allclose(penalized_advantages(reward, cost, 1.0, normalized=False), [-2.0, 3.0])
    with pytest.raises(ValueError, match="multiplier must be finite and >= 0"):
        penalized_advantages(reward, cost, -1.0)
