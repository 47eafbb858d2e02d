"""Conjugate gradient, Fisher-vector products and the TRPO step."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.func import functional_call

from safeil.rl.networks import GaussianPolicy, gaussian_kl
from safeil.rl.policy_step import PolicyBatch
from safeil.rl.trust_region import (
    TRPOConfig,
    TRPOStep,
    conjugate_gradient,
    fisher_vector_product_function,
    flat_parameters,
    set_flat_parameters,
)


def test_conjugate_gradient_solves_known_spd_system():
    a = torch.tensor([[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]], dtype=torch.float64)
    x_true = torch.tensor([1.0, -2.0, 0.5], dtype=torch.float64)
    b = a @ x_true
    x = conjugate_gradient(lambda v: a @ v, b, iterations=3)
    torch.testing.assert_close(x, x_true, rtol=1e-10, atol=1e-10)


def test_conjugate_gradient_random_spd_system():
    generator = torch.Generator().manual_seed(0)
    m = torch.randn(20, 20, generator=generator, dtype=torch.float64)
    a = m @ m.T + 20 * torch.eye(20, dtype=torch.float64)
    b = torch.randn(20, generator=generator, dtype=torch.float64)
    x = conjugate_gradient(lambda v: a @ v, b, iterations=20, residual_tolerance=1e-24)
    torch.testing.assert_close(x, torch.linalg.solve(a, b), rtol=1e-8, atol=1e-8)


def _small_policy() -> GaussianPolicy:
    torch.manual_seed(0)
    policy = GaussianPolicy(3, 2, (5,), log_std_init=-0.3).double()
    with torch.no_grad():
        for parameter in policy.parameters():
            parameter.add_(0.3 * torch.randn_like(parameter))
    return policy


def test_fisher_vector_product_equals_explicit_kl_hessian():
    policy = _small_policy()
    observations = torch.randn(11, 3, dtype=torch.float64)
    old_mean, old_log_std = policy.frozen(observations)
    theta = flat_parameters(policy.parameters())
    names = [name for name, _ in policy.named_parameters()]
    shapes = [parameter.shape for parameter in policy.parameters()]

    def mean_kl(flat: torch.Tensor) -> torch.Tensor:
        params, offset = {}, 0
        for name, shape in zip(names, shapes, strict=True):
            size = int(np.prod(shape))
            params[name] = flat[offset : offset + size].view(shape)
            offset += size
        mean, log_std = functional_call(policy, params, (observations,))
        return gaussian_kl(old_mean, old_log_std, mean, log_std).mean()

    hessian = torch.autograd.functional.hessian(mean_kl, theta)
    vector = torch.randn(theta.numel(), dtype=torch.float64)
    product = fisher_vector_product_function(policy, observations, damping=0.1)
    torch.testing.assert_close(product(vector), hessian @ vector + 0.1 * vector, rtol=1e-9, atol=1e-9)


def test_flat_parameters_round_trip():
    policy = _small_policy()
    theta = flat_parameters(policy.parameters())
    set_flat_parameters(policy.parameters(), theta * 2)
    torch.testing.assert_close(flat_parameters(policy.parameters()), theta * 2)


def _batch(policy: GaussianPolicy, size: int, scale: float, seed: int) -> PolicyBatch:
    generator = torch.Generator().manual_seed(seed)
    observations = torch.randn(size, policy.observation_dim, generator=generator)
    with torch.no_grad():
        actions = policy.distribution(observations).sample()
    advantages = scale * torch.randn(size, generator=generator)
    return PolicyBatch(observations, actions, advantages, advantages, torch.zeros(size), 0.0)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
def test_trpo_step_never_exceeds_kl_bound_and_never_worsens_surrogate(seed: int, scale: float):
    torch.manual_seed(seed)
    policy = GaussianPolicy(4, 2, (16, 16))
    batch = _batch(policy, 512, scale, seed)
    old_mean, old_log_std = policy.frozen(batch.observations)
    config = TRPOConfig(max_kl=0.01, fisher_fraction=0.25)
    metrics = TRPOStep(config).update(policy, batch, np.random.default_rng(seed))
    with torch.no_grad():
        mean, log_std = policy(batch.observations)
        kl = float(gaussian_kl(old_mean, old_log_std, mean, log_std).mean())
    assert kl <= config.max_kl
    assert metrics["kl"] == pytest.approx(kl, rel=1e-4, abs=1e-9)
    assert metrics["surrogate_improvement"] >= 0.0
    assert metrics["step_fraction"] > 0  # a random linear objective is always improvable


def test_trpo_step_moves_mean_towards_positive_advantage_actions():
    torch.manual_seed(0)
    policy = GaussianPolicy(2, 1, (8,))
    observations = torch.randn(1000, 2)
    actions = torch.randn(1000, 1)
    advantages = actions[:, 0].clone()  # larger actions are better
    batch = PolicyBatch(observations, actions, advantages, advantages, torch.zeros(1000), 0.0)
    before = float(policy(observations)[0].mean().detach())
    TRPOStep(TRPOConfig()).update(policy, batch, np.random.default_rng(0))
    assert float(policy(observations)[0].mean().detach()) > before


def test_invalid_trpo_config_messages():
    with pytest.raises(ValueError, match="max_kl must be finite and > 0, got -1"):
        TRPOConfig(max_kl=-1.0)
    with pytest.raises(ValueError, match="fisher_fraction must be in"):
        TRPOConfig(fisher_fraction=0.0)
