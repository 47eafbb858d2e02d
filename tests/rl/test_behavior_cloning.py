"""Behaviour cloning: the loss against the Gaussian log-likelihood by hand, and recovery of a known expert."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from safeil.rl.behavior_cloning import BehaviorCloningConfig, behavior_cloning_loss, clone_behavior
from safeil.rl.networks import GaussianPolicy


def test_loss_is_the_negative_gaussian_log_likelihood_by_hand() -> None:
    policy = GaussianPolicy(3, 2, hidden_sizes=(4,), log_std_init=math.log(0.5))
    for parameter in policy.mean_network.parameters():
        torch.nn.init.zeros_(parameter)  # mean 0 everywhere
    observations = torch.randn(2, 3)
    actions = torch.tensor([[0.5, -1.0], [0.0, 0.25]])
    # log N(a; 0, 0.5^2) per component = -a^2 / (2 * 0.25) - log(0.5) - log(2 pi) / 2; summed over 2 dims.
    by_hand = [
        sum(-(a * a) / 0.5 - math.log(0.5) - 0.5 * math.log(2 * math.pi) for a in row) for row in actions.tolist()
    ]
    expected = -(by_hand[0] + by_hand[1]) / 2
    with torch.no_grad():
        loss = float(behavior_cloning_loss(policy, observations, actions))
    assert loss == pytest.approx(expected, rel=1e-6)


def test_cloning_recovers_a_linear_gaussian_expert() -> None:
    rng = np.random.default_rng(0)
    observations = rng.standard_normal((4000, 3)).astype(np.float32)
    weights = np.array([[0.5, -0.3], [0.2, 0.4], [-0.1, 0.1]])
    noise_std = np.array([0.1, 0.3])
    actions = observations @ weights + noise_std * rng.standard_normal((4000, 2))
    torch.manual_seed(0)
    policy = GaussianPolicy(3, 2, hidden_sizes=(32,))
    losses = clone_behavior(policy, observations, actions, BehaviorCloningConfig(epochs=100, learning_rate=3e-3), 0)
    assert losses[-1] < losses[0]
    test = rng.standard_normal((500, 3)).astype(np.float32)
    with torch.no_grad():
        mean, log_std = policy(torch.from_numpy(test))
    # The fitted mean is the expert's linear map (an unfitted mean of ~0 is off by ~0.45 RMS).
    assert np.sqrt(np.mean((mean.numpy() - test @ weights) ** 2)) < 0.05
    np.testing.assert_allclose(log_std.detach().exp().numpy(), noise_std, rtol=0.15)


def test_bad_settings_and_inputs_are_named() -> None:
    with pytest.raises(ValueError, match="epochs must be an integer >= 1, got 0"):
        BehaviorCloningConfig(epochs=0)
    with pytest.raises(ValueError, match="learning_rate must be finite and > 0, got nan"):
        BehaviorCloningConfig(learning_rate=float("nan"))
    with pytest.raises(ValueError, match="need matching non-empty"):
        clone_behavior(GaussianPolicy(3, 2), np.zeros((5, 3)), np.zeros((4, 2)), BehaviorCloningConfig(), 0)
