"""The learner: everything that learns in an on-policy run, how it is built, and what its checkpoint holds.

:func:`build_learner` makes fresh networks and components from an
:class:`~safeil.algos.config.OnPolicyConfig`; :func:`learner_state_dict` and :func:`load_learner_state`
turn a :class:`Learner` into the training state of ``checkpoint.pt`` (``safeil.algos.runs``) and back.
The trainer that runs its epochs is ``safeil.algos.onpolicy``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from safeil.algos.config import OnPolicyConfig, config_to_json
from safeil.algos.memory import check_training_fits
from safeil.envs.protocol import SafeVectorEnv
from safeil.rl.confidence import ConfidenceCostTarget, CostTarget, FixedCostTarget
from safeil.rl.cpo import CPOStep
from safeil.rl.multipliers import (
    GradientMultiplier,
    GradientMultiplierConfig,
    Multiplier,
    NoMultiplier,
    PIDMultiplier,
    PIDMultiplierConfig,
)
from safeil.rl.networks import GaussianPolicy, ValueNetwork
from safeil.rl.normalization import ObservationNormalizer
from safeil.rl.policy_step import PolicyStep
from safeil.rl.policy_step_configs import CPOConfig, PPOConfig, TRPOConfig
from safeil.rl.ppo import PPOClipStep
from safeil.rl.reward_source import RewardSource
from safeil.rl.trust_region import TRPOStep

CHECKPOINT_FORMAT = "safeil-onpolicy-v1"


@dataclass
class Learner:
    """Everything that learns, i.e. everything a checkpoint holds.

    The trainer passes these components to the phase functions explicitly; the dataclass only
    groups them for construction and checkpointing.
    """

    config: OnPolicyConfig
    observation_dim: int
    action_dim: int
    policy: GaussianPolicy
    reward_critic: ValueNetwork
    cost_critic: ValueNetwork
    reward_critic_optimizer: torch.optim.Adam
    cost_critic_optimizer: torch.optim.Adam
    normalizer: ObservationNormalizer
    policy_step: PolicyStep
    multiplier: Multiplier
    cost_target: CostTarget
    rng: np.random.Generator
    action_low: tuple[float, ...]
    action_high: tuple[float, ...]
    epoch: int = 0
    total_env_steps: int = 0
    cumulative_cost: float = 0.0


def build_policy_step(config: OnPolicyConfig, policy: GaussianPolicy) -> PolicyStep:
    step = config.policy_step
    if isinstance(step, TRPOConfig):
        return TRPOStep(step)
    if isinstance(step, PPOConfig):
        return PPOClipStep(step, policy)
    if isinstance(step, CPOConfig):
        return CPOStep(step)
    raise ValueError(f"unsupported policy step {step!r}")


def build_multiplier(config: OnPolicyConfig) -> Multiplier:
    if isinstance(config.multiplier, GradientMultiplierConfig):
        return GradientMultiplier(config.multiplier)
    if isinstance(config.multiplier, PIDMultiplierConfig):
        return PIDMultiplier(config.multiplier)
    return NoMultiplier()


def build_cost_target(config: OnPolicyConfig) -> CostTarget:
    """What the multiplier aims at: under d_0 by the safety test's margin with a confidence, else
    ``config.cost_target``."""
    if config.confidence is not None:
        return ConfidenceCostTarget(config.cost_limit, config.confidence)
    return FixedCostTarget(config.cost_target)


def build_learner(
    config: OnPolicyConfig,
    observation_dim: int,
    action_dim: int,
    action_low: tuple[float, ...] | None = None,
    action_high: tuple[float, ...] | None = None,
) -> Learner:
    """Fresh networks and components, seeded by ``config.seed``; the action bounds (default [-1, 1])
    are recorded in checkpoints so that a loaded policy clips like the training rollouts."""
    check_training_fits(config, observation_dim, action_dim)
    with torch.random.fork_rng():
        torch.manual_seed(config.seed)
        policy = GaussianPolicy(
            observation_dim, action_dim, config.hidden_sizes, config.activation, config.log_std_init
        )
        reward_critic = ValueNetwork(observation_dim, config.hidden_sizes, config.activation)
        cost_critic = ValueNetwork(observation_dim, config.hidden_sizes, config.activation)
    return Learner(
        config=config,
        observation_dim=observation_dim,
        action_dim=action_dim,
        policy=policy,
        reward_critic=reward_critic,
        cost_critic=cost_critic,
        reward_critic_optimizer=torch.optim.Adam(reward_critic.parameters(), lr=config.critic_learning_rate),
        cost_critic_optimizer=torch.optim.Adam(cost_critic.parameters(), lr=config.critic_learning_rate),
        normalizer=ObservationNormalizer(observation_dim, clip=config.observation_clip),
        policy_step=build_policy_step(config, policy),
        multiplier=build_multiplier(config),
        cost_target=build_cost_target(config),
        rng=np.random.default_rng(np.random.SeedSequence([config.seed, 1])),
        action_low=tuple(action_low) if action_low is not None else (-1.0,) * action_dim,
        action_high=tuple(action_high) if action_high is not None else (1.0,) * action_dim,
    )


def build_learner_for(config: OnPolicyConfig, env: SafeVectorEnv) -> Learner:
    """:func:`build_learner` with the dimensions and action bounds of ``env``."""
    return build_learner(
        config,
        int(np.prod(env.single_observation_space.shape)),
        int(np.prod(env.single_action_space.shape)),
        tuple(np.asarray(env.single_action_space.low, dtype=float).reshape(-1).tolist()),
        tuple(np.asarray(env.single_action_space.high, dtype=float).reshape(-1).tolist()),
    )


def learner_state_dict(learner: Learner, reward_source: RewardSource, env_id: str) -> dict[str, Any]:
    """The full training state (see ``safeil.algos.runs``); tensors and plain containers only."""
    return {
        "format": CHECKPOINT_FORMAT,
        "epoch": learner.epoch,
        "total_env_steps": learner.total_env_steps,
        "cumulative_cost": learner.cumulative_cost,
        "policy": learner.policy.state_dict(),
        "reward_critic": learner.reward_critic.state_dict(),
        "cost_critic": learner.cost_critic.state_dict(),
        "reward_critic_optimizer": learner.reward_critic_optimizer.state_dict(),
        "cost_critic_optimizer": learner.cost_critic_optimizer.state_dict(),
        "normalizer": learner.normalizer.state_dict(),
        "policy_step": learner.policy_step.state_dict(),
        "multiplier": learner.multiplier.state_dict(),
        "cost_target": learner.cost_target.state_dict(),
        "reward_source": reward_source.state_dict(),
        # The generator state holds 128-bit integers; JSON keeps it a plain string.
        "rng": json.dumps(learner.rng.bit_generator.state),
        "metadata": {
            "env_id": env_id,
            "observation_dim": learner.observation_dim,
            "action_dim": learner.action_dim,
            "action_low": list(learner.action_low),
            "action_high": list(learner.action_high),
            "algorithm": learner.config.algorithm,
            "cost_limit": learner.config.cost_limit,
            "config": config_to_json(learner.config),
        },
    }


def load_learner_state(learner: Learner, reward_source: RewardSource, state: dict[str, Any]) -> None:
    """Restore a :func:`learner_state_dict` into ``learner`` (and ``reward_source``)."""
    if state.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"unsupported checkpoint format {state.get('format')!r}; expected {CHECKPOINT_FORMAT}")
    metadata = state["metadata"]
    if (metadata["observation_dim"], metadata["action_dim"]) != (learner.observation_dim, learner.action_dim):
        raise ValueError(
            f"checkpoint is for observation_dim {metadata['observation_dim']} and action_dim "
            f"{metadata['action_dim']}, but the environment has observation_dim {learner.observation_dim} "
            f"and action_dim {learner.action_dim}"
        )
    learner.policy.load_state_dict(state["policy"])
    learner.reward_critic.load_state_dict(state["reward_critic"])
    learner.cost_critic.load_state_dict(state["cost_critic"])
    learner.reward_critic_optimizer.load_state_dict(state["reward_critic_optimizer"])
    learner.cost_critic_optimizer.load_state_dict(state["cost_critic_optimizer"])
    learner.normalizer.load_state_dict(state["normalizer"])
    learner.policy_step.load_state_dict(state["policy_step"])
    learner.multiplier.load_state_dict(state["multiplier"])
    learner.cost_target.load_state_dict(state.get("cost_target", {}))  # absent in runs without a confidence
    reward_source.load_state_dict(state["reward_source"])
    learner.rng.bit_generator.state = json.loads(state["rng"])
    learner.epoch = int(state["epoch"])
    learner.total_env_steps = int(state["total_env_steps"])
    learner.cumulative_cost = float(state["cumulative_cost"])
