"""The GAIL discriminator (Eq. 16) and its imitation reward."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from safeil.algos.imitation_reward import DiscriminatorReward
from safeil.rl.discriminator import (
    Discriminator,
    DiscriminatorConfig,
    discriminator_loss,
    gradient_penalty,
    imitation_reward,
)


def test_loss_at_chance_matches_hand_computation() -> None:
    # D = 0.5 everywhere: each cross-entropy term is log 2; the Bernoulli entropy is log 2.
    logits = torch.zeros(4)
    loss, metrics = discriminator_loss(logits, logits, entropy_coefficient=0.1)
    assert float(loss) == pytest.approx(2 * math.log(2) - 0.1 * math.log(2), rel=1e-6)
    assert metrics["entropy"] == pytest.approx(math.log(2), rel=1e-6)


def test_loss_of_confident_logits_matches_hand_computation() -> None:
    expert, policy = torch.tensor([2.0]), torch.tensor([-1.0])
    loss, _ = discriminator_loss(expert, policy, entropy_coefficient=0.0)
    # -log sigmoid(2) - log(1 - sigmoid(-1))
    expected = -math.log(1 / (1 + math.exp(-2.0))) - math.log(1 - 1 / (1 + math.exp(1.0)))
    assert float(loss) == pytest.approx(expected, rel=1e-6)


def test_imitation_reward_is_minus_log_one_minus_d_and_increasing() -> None:
    logits = torch.linspace(-5, 5, 11)
    reward = imitation_reward(logits, "softplus")
    expected = -torch.log(1 - torch.sigmoid(logits.double()))
    torch.testing.assert_close(reward.double(), expected, rtol=1e-5, atol=1e-6)
    assert bool((reward[1:] > reward[:-1]).all()) and bool((reward > 0).all())


def test_the_logit_reward_is_log_d_minus_log_one_minus_d_and_keeps_its_slope_where_softplus_flattens() -> None:
    logits = torch.linspace(-10, 5, 16)
    expert_probability = torch.sigmoid(logits.double())
    expected = torch.log(expert_probability) - torch.log(1 - expert_probability)
    torch.testing.assert_close(imitation_reward(logits, "logit").double(), expected, rtol=1e-5, atol=1e-5)
    # Two pairs the discriminator is sure are the policy's: softplus tells them apart by ~3e-4, the logit by 2.
    sure = torch.tensor([-10.0, -8.0])
    assert float(torch.diff(imitation_reward(sure, "softplus"))) == pytest.approx(
        math.log1p(math.exp(-8)) - math.log1p(math.exp(-10)), rel=1e-4
    )
    assert float(torch.diff(imitation_reward(sure, "logit"))) == pytest.approx(2.0)


def test_an_unknown_reward_form_is_refused_in_one_line() -> None:
    with pytest.raises(ValueError, match=r"^reward_form must be one of softplus, logit, got 'log'$"):
        DiscriminatorConfig(reward_form="log")
    with pytest.raises(ValueError, match=r"^form must be one of softplus, logit, got 'log'$"):
        imitation_reward(torch.zeros(1), "log")


def test_discriminator_separates_two_known_distributions_and_rewards_the_expert_one() -> None:
    rng = np.random.default_rng(0)
    observations = rng.normal(size=(2000, 3))
    expert_actions = rng.normal(0.5, 0.1, size=(2000, 1))
    policy_actions = rng.normal(-0.5, 0.1, size=(2000, 1))
    reward_source = DiscriminatorReward(
        observations, expert_actions, DiscriminatorConfig(learning_rate=3e-3, minibatch_size=200), seed=0
    )
    for _ in range(20):
        metrics = reward_source.update(observations, policy_actions, rng)
    assert metrics["discriminator_expert_accuracy"] > 0.95
    assert metrics["discriminator_policy_accuracy"] > 0.95
    expert_logits = reward_source.logits(observations[:200], expert_actions[:200])
    policy_logits = reward_source.logits(observations[:200], policy_actions[:200])
    assert expert_logits.min() > policy_logits.max()
    # The reward grows as the pair looks more expert-like: along a path from policy to expert actions.
    path = np.linspace(-0.5, 0.5, 11)[:, None]
    rewards = reward_source.logits(np.zeros((11, 3)), path)
    assert np.all(np.diff(rewards) > 0)


def test_rejects_bad_expert_arrays_and_penalty() -> None:
    config = DiscriminatorConfig()
    with pytest.raises(ValueError, match="same, non-zero number"):
        DiscriminatorReward(np.zeros((3, 2)), np.zeros((2, 1)), config)
    with pytest.raises(ValueError, match="penalty"):
        DiscriminatorReward(np.zeros((3, 2)), np.zeros((3, 1)), config, penalty=-1.0)
    with pytest.raises(ValueError, match="learning_rate"):
        DiscriminatorConfig(learning_rate=0.0)


def test_gradient_penalty_of_a_linear_discriminator_matches_hand_computation() -> None:
    # logit = w . (s, a) + b has the input gradient w everywhere: penalty (||w|| - 1)^2 whatever the mix,
    # and its gradient in w is 2 (||w|| - 1) w / ||w||. Here w = (3, 0, 4): ||w|| = 5, penalty 16.
    network = Discriminator(2, 1, hidden_sizes=())
    with torch.no_grad():
        network.network[0].weight.copy_(torch.tensor([[3.0, 0.0, 4.0]]))
        network.network[0].bias.fill_(0.7)
    rng = np.random.default_rng(1)
    expert = (torch.from_numpy(rng.normal(size=(6, 2))).float(), torch.from_numpy(rng.normal(size=(6, 1))).float())
    policy = (torch.from_numpy(rng.normal(size=(6, 2))).float(), torch.from_numpy(rng.normal(size=(6, 1))).float())
    penalty = gradient_penalty(network, expert, policy, torch.from_numpy(rng.random(6, dtype=np.float32)))
    assert float(penalty.detach()) == pytest.approx(16.0, rel=1e-6)
    penalty.backward()
    torch.testing.assert_close(network.network[0].weight.grad, torch.tensor([[4.8, 0.0, 6.4]]))


def test_gradient_penalty_interpolates_between_the_pairs() -> None:
    # logit = x0^2 / 2 has the input gradient (x0, 0, 0): at u = 1 it is the expert's x0, at u = 0 the policy's.
    class Square(torch.nn.Module):
        def forward(self, observations: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
            return 0.5 * observations[:, 0] ** 2 + 0 * actions[:, 0]

    expert = (torch.tensor([[3.0, 1.0]]), torch.tensor([[0.0]]))
    policy = (torch.tensor([[-2.0, 5.0]]), torch.tensor([[1.0]]))
    for mix, x0 in ((1.0, 3.0), (0.0, -2.0), (0.5, 0.5)):
        penalty = gradient_penalty(Square(), expert, policy, torch.tensor([mix]))  # type: ignore[arg-type]
        assert float(penalty.detach()) == pytest.approx((abs(x0) - 1) ** 2)


def test_gradient_penalty_flattens_the_discriminator_and_is_off_by_default() -> None:
    rng = np.random.default_rng(0)
    observations = rng.normal(size=(2000, 3))
    expert_actions = rng.normal(0.5, 0.1, size=(2000, 1))
    policy_actions = rng.normal(-0.5, 0.1, size=(2000, 1))
    slopes = {}
    for weight in (0.0, 10.0):
        config = DiscriminatorConfig(learning_rate=3e-3, minibatch_size=200, gradient_penalty=weight)
        reward_source = DiscriminatorReward(observations, expert_actions, config, seed=0)
        update_rng = np.random.default_rng(0)
        for _ in range(5):
            metrics = reward_source.update(observations, policy_actions, update_rng)
        assert ("discriminator_gradient_penalty" in metrics) == bool(weight)
        logits = reward_source.logits(np.zeros((2, 3)), np.array([[-0.5], [0.5]]))
        slopes[weight] = float(logits[1] - logits[0])  # the logit's rise over one unit of action
        # Off, the update draws nothing more from the generator than before the penalty existed.
        if not weight:
            assert update_rng.bit_generator.state == _generator_after_plain_updates(5, 2000, 200)
    assert slopes[0.0] > 3.0 and 0 < slopes[10.0] < 2.0
    with pytest.raises(ValueError, match="gradient_penalty"):
        DiscriminatorConfig(gradient_penalty=-1.0)


def _generator_after_plain_updates(updates: int, size: int, minibatch: int) -> dict:
    rng = np.random.default_rng(0)
    for _ in range(updates):
        rng.permutation(size)
        for _ in range(size // minibatch):
            rng.integers(0, size, size=minibatch)
    return rng.bit_generator.state
