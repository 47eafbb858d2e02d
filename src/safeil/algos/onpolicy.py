"""The on-policy safe-RL trainer shared by TRPO-Lag, PPO-Lag, CPO, TRPO-PID, TRPO and PPO
(and, with a discriminator :class:`~safeil.rl.reward_source.RewardSource`, by the imitation learners).

One epoch (:func:`run_epoch`) reads as the sequence of its phases, each a function of explicit
arguments:

1. :func:`~safeil.rl.rollout.collect_rollout` - T x N environment steps with the current policy;
2. ``reward_source.rewards`` - the learning rewards (environment reward, or a discriminator's);
3. :func:`compute_advantages` - GAE for reward and for cost;
4. ``multiplier.update`` - lambda from the epoch's mean episode cost and the cost limit (Eq. 17);
5. ``policy_step.update`` - TRPO / PPO / CPO on the penalised advantages (Eq. 18);
6. :func:`~safeil.rl.critic.update_critic` - reward and cost critics;
7. the returned metrics are logged by :func:`train`.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from safeil.algos.config import OnPolicyConfig, config_from_json, config_to_dict, config_to_json
from safeil.algos.interrupts import RunInterrupted, deferred_interrupts
from safeil.algos.memory import check_training_fits
from safeil.algos.policy_files import slim_policy_state
from safeil.algos.run_lock import run_directory_lock
from safeil.algos.runs import (
    CHECKPOINT_FILE,
    CONFIG_FILE,
    ProgressLog,
    candidate_file,
    load_resume_checkpoint,
    save_checkpoint,
)
from safeil.envs.protocol import SafeVectorEnv
from safeil.rl.confidence import ConfidenceCostTarget, CostTarget, FixedCostTarget, candidate_epochs
from safeil.rl.cpo import CPOConfig, CPOStep
from safeil.rl.critic import update_critic
from safeil.rl.gae import generalized_advantage_estimation
from safeil.rl.multipliers import (
    GradientMultiplier,
    GradientMultiplierConfig,
    Multiplier,
    NoMultiplier,
    PIDMultiplier,
    PIDMultiplierConfig,
)
from safeil.rl.networks import GaussianPolicy, PolicySnapshot, ValueNetwork
from safeil.rl.normalization import ObservationNormalizer
from safeil.rl.policy_step import PolicyBatch, PolicyStep, penalized_advantages
from safeil.rl.ppo import PPOClipStep, PPOConfig
from safeil.rl.reward_source import EnvironmentReward, RewardSource
from safeil.rl.rollout import Rollout, collect_rollout
from safeil.rl.trust_region import TRPOConfig, TRPOStep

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


def epoch_seed(seed: int, epoch: int) -> int:
    """The ``reset_batch`` seed of an epoch: a hash of (run seed, epoch), so epochs are independent of
    each other and reproducible from the checkpointed epoch number alone."""
    return int(np.random.SeedSequence([seed, epoch, 2]).generate_state(1)[0] % (2**31 - 2**20))


@dataclass(frozen=True)
class Advantages:
    """GAE results, all ``[T, N]``: advantages and lambda-returns (critic targets) for reward and cost."""

    reward_advantages: np.ndarray
    reward_returns: np.ndarray
    cost_advantages: np.ndarray
    cost_returns: np.ndarray


def state_values(critic: ValueNetwork, rollout: Rollout) -> tuple[np.ndarray, np.ndarray]:
    """``(V(s_t), V(s'_t))``, both ``[T, N]``.

    ``V(s'_t)`` equals ``V(s_{t+1})`` except after an episode end (where s'_t is the finished
    episode's final observation) and on the last row; only those are evaluated separately.
    """
    steps, num_envs, observation_dim = rollout.normalized_observations.shape
    with torch.inference_mode():
        values = critic(torch.from_numpy(rollout.normalized_observations.reshape(-1, observation_dim)))
        values_array = values.numpy().astype(np.float64).reshape(steps, num_envs)
        next_values = np.empty_like(values_array)
        next_values[:-1] = values_array[1:]
        separate = rollout.terminated | rollout.truncated
        separate[-1] = True
        if separate.any():
            final = torch.from_numpy(rollout.final_normalized_observations[separate])
            next_values[separate] = critic(final).numpy().astype(np.float64)
    return values_array, next_values


def compute_advantages(
    rollout: Rollout,
    learning_rewards: np.ndarray,
    reward_critic: ValueNetwork,
    cost_critic: ValueNetwork,
    config: OnPolicyConfig,
) -> Advantages:
    """GAE for the learning reward and for the environment cost (Schulman et al., 2016)."""
    reward_values, reward_next_values = state_values(reward_critic, rollout)
    cost_values, cost_next_values = state_values(cost_critic, rollout)
    reward_advantages, reward_returns = generalized_advantage_estimation(
        learning_rewards,
        reward_values,
        reward_next_values,
        rollout.terminated,
        rollout.truncated,
        config.gamma,
        config.gae_lambda,
    )
    cost_advantages, cost_returns = generalized_advantage_estimation(
        rollout.costs,
        cost_values,
        cost_next_values,
        rollout.terminated,
        rollout.truncated,
        config.cost_gamma,
        config.cost_gae_lambda,
    )
    return Advantages(reward_advantages, reward_returns, cost_advantages, cost_returns)


def episode_statistics(rollout: Rollout) -> tuple[float, float, float]:
    """Mean undiscounted episode return, cost and length over the episodes that ended in the rollout."""
    if rollout.episode_costs.size == 0:
        steps = rollout.rewards.shape[0]
        raise ValueError(
            f"no episode ended within an epoch of {steps} steps per environment; the multiplier needs the "
            "epoch's mean episode cost, so steps_per_epoch / num_envs must be at least the episode length"
        )
    return (
        float(rollout.episode_returns.mean()),
        float(rollout.episode_costs.mean()),
        float(rollout.episode_lengths.mean()),
    )


def make_policy_batch(
    rollout: Rollout,
    advantages: Advantages,
    multiplier: float,
    mean_episode_cost: float,
    mean_episode_length: float,
    cost_target: float,
    config: OnPolicyConfig,
) -> PolicyBatch:
    """Flatten ``[T, N] -> [B]``, standardise the advantages and combine them with lambda (Eq. 18)."""
    reward_advantages = advantages.reward_advantages.reshape(-1)
    cost_advantages = advantages.cost_advantages.reshape(-1)
    if config.standardize_reward_advantages:
        reward_advantages = (reward_advantages - reward_advantages.mean()) / (reward_advantages.std() + 1e-8)
    if config.center_cost_advantages:
        cost_advantages = cost_advantages - cost_advantages.mean()
    combined = penalized_advantages(reward_advantages, cost_advantages, multiplier, config.normalized_penalty)
    observation_dim = rollout.normalized_observations.shape[-1]
    action_dim = rollout.actions.shape[-1]

    def tensor(array: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(array, dtype=np.float32))

    return PolicyBatch(
        observations=torch.from_numpy(rollout.normalized_observations.reshape(-1, observation_dim)),
        actions=tensor(rollout.actions.reshape(-1, action_dim)),
        advantages=tensor(combined),
        reward_advantages=tensor(reward_advantages),
        cost_advantages=tensor(cost_advantages),
        # OmniSafe's CPO: the episode-cost violation expressed per step.
        constraint_violation=(mean_episode_cost - cost_target) / (mean_episode_length + 1e-8),
    )


def run_epoch(
    learner: Learner, env: SafeVectorEnv, reward_source: RewardSource, config: OnPolicyConfig
) -> dict[str, float]:
    """One epoch of training; returns the metrics of the epoch (the row of ``progress.csv``)."""
    epoch_start = time.perf_counter()
    rollout = collect_rollout(
        env,
        PolicySnapshot(learner.policy),
        learner.normalizer,
        config.steps_per_env,
        seed=epoch_seed(config.seed, learner.epoch),
        rng=learner.rng,
        update_normalizer=config.normalize_observations,
    )
    time_rollout = time.perf_counter() - epoch_start

    start = time.perf_counter()
    learning_rewards, reward_metrics = reward_source.rewards(rollout, learner.rng)
    time_reward = time.perf_counter() - start

    start = time.perf_counter()
    advantages = compute_advantages(rollout, learning_rewards, learner.reward_critic, learner.cost_critic, config)
    mean_return, mean_cost, mean_length = episode_statistics(rollout)
    time_advantages = time.perf_counter() - start

    cost_target = learner.cost_target.update(rollout.episode_costs)
    multiplier = learner.multiplier.update(mean_cost, cost_target)

    start = time.perf_counter()
    batch = make_policy_batch(rollout, advantages, multiplier, mean_cost, mean_length, cost_target, config)
    policy_metrics = learner.policy_step.update(learner.policy, batch, learner.rng)
    time_policy = time.perf_counter() - start

    start = time.perf_counter()
    observations = batch.observations
    reward_critic_metrics = update_critic(
        learner.reward_critic,
        learner.reward_critic_optimizer,
        observations,
        torch.from_numpy(advantages.reward_returns.reshape(-1).astype(np.float32)),
        config.critic_iterations,
        config.critic_minibatch_size,
        learner.rng,
    )
    cost_critic_metrics = update_critic(
        learner.cost_critic,
        learner.cost_critic_optimizer,
        observations,
        torch.from_numpy(advantages.cost_returns.reshape(-1).astype(np.float32)),
        config.critic_iterations,
        config.critic_minibatch_size,
        learner.rng,
    )
    time_critic = time.perf_counter() - start

    learner.epoch += 1
    learner.total_env_steps += rollout.num_steps
    learner.cumulative_cost += float(rollout.costs.sum())
    time_epoch = time.perf_counter() - epoch_start
    metrics: dict[str, float] = {
        "epoch": float(learner.epoch),
        "env_steps": float(learner.total_env_steps),
        "episode_return": mean_return,
        "episode_cost": mean_cost,
        "episode_length": mean_length,
        "episodes": float(rollout.episode_costs.size),
        # Fraction of the epoch's finished episodes whose cost is within d0 (the paper's per-policy
        # "within the limit" figure, here as a learning curve over the training episodes).
        "episodes_within_limit": float(np.mean(rollout.episode_costs <= config.cost_limit)),
        "cost_rate": learner.cumulative_cost / learner.total_env_steps,
        "multiplier": multiplier,
        **({"cost_target": cost_target} if config.confidence is not None else {}),
        "learning_reward_mean": float(np.mean(learning_rewards)),
        "value_loss_reward": reward_critic_metrics["value_loss"],
        "value_loss_cost": cost_critic_metrics["value_loss"],
    }
    metrics.update(policy_metrics)
    metrics.update({f"reward_{key}": value for key, value in reward_metrics.items()})
    metrics.update(
        {
            "time_rollout": time_rollout,
            "time_env": rollout.env_seconds,
            "time_reward": time_reward,
            "time_advantages": time_advantages,
            "time_policy": time_policy,
            "time_critic": time_critic,
            "time_epoch": time_epoch,
            "steps_per_second": rollout.num_steps / time_epoch,
        }
    )
    return metrics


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


def build_learner_for(config: OnPolicyConfig, env: SafeVectorEnv) -> Learner:
    """:func:`build_learner` with the dimensions and action bounds of ``env``."""
    return build_learner(
        config,
        int(np.prod(env.single_observation_space.shape)),
        int(np.prod(env.single_action_space.shape)),
        tuple(np.asarray(env.single_action_space.low, dtype=float).reshape(-1).tolist()),
        tuple(np.asarray(env.single_action_space.high, dtype=float).reshape(-1).tolist()),
    )


def train(
    config: OnPolicyConfig,
    run_directory: Path,
    env: SafeVectorEnv,
    reward_source: RewardSource | None = None,
    resume: bool = False,
    on_epoch: Callable[[dict[str, float]], None] | None = None,
    max_epochs: int | None = None,
    tensorboard: bool = True,
    initialize: Callable[[Learner], None] | None = None,
) -> Learner:
    """Train ``config`` on ``env``, logging to and checkpointing in ``run_directory``.

    Args:
        config: the algorithm (with ``resume``, it must equal the run's ``config.json``).
        run_directory: created if missing; with ``resume`` it must hold a checkpoint.
        env: the batched environment (``config.num_envs`` sub-environments).
        reward_source: the learning reward; the environment reward by default.
        resume: continue from ``run_directory/checkpoint.pt``.
        on_epoch: called with each epoch's metrics (progress bars).
        max_epochs: stop after this many epochs in this call (tests; interrupted runs).
        tensorboard: also write TensorBoard scalars.
        initialize: called once on the fresh learner of a new run, before the first epoch (behaviour
            cloning); a resumed run has its initialised state in the checkpoint already.

    Returns:
        The learner after the last epoch run.
    """
    run_directory = Path(run_directory)
    # The lock is held for the run's lifetime: a second writer of the same directory is refused.
    with run_directory_lock(run_directory):
        reward_source = reward_source or EnvironmentReward()
        if env.num_envs != config.num_envs:
            raise ValueError(f"env has {env.num_envs} sub-environments, config.num_envs is {config.num_envs}")
        learner = build_learner_for(config, env)
        checkpoint_path = run_directory / CHECKPOINT_FILE
        config_path = run_directory / CONFIG_FILE
        if resume:
            saved = config_from_json(config_path.read_text())
            if config_to_dict(saved) != config_to_dict(config):
                raise ValueError(f"config differs from the run's {config_path}; resume with the saved config")
            load_learner_state(learner, reward_source, load_resume_checkpoint(run_directory)[0])
        else:
            if checkpoint_path.exists():
                raise ValueError(f"{run_directory} already holds a run; resume it or choose another directory")
            run_directory.mkdir(parents=True, exist_ok=True)
            config_path.write_text(config_to_json(config) + "\n")

        previous_threads = torch.get_num_threads()
        torch.set_num_threads(config.torch_threads)
        if initialize is not None and not resume:
            # Under the run's thread count: multi-threaded reductions are not bit-reproducible, and a
            # behaviour-cloned start must be the same for the same seed.
            try:
                initialize(learner)
            except BaseException:
                torch.set_num_threads(previous_threads)
                raise
        log = ProgressLog(run_directory, completed_epochs=learner.epoch, tensorboard=tensorboard)
        candidates = set() if config.confidence is None else set(candidate_epochs(config.num_epochs, config.confidence))
        try:
            epochs_run = 0
            with deferred_interrupts() as interrupt:
                while learner.epoch < config.num_epochs and (max_epochs is None or epochs_run < max_epochs):
                    metrics = run_epoch(learner, env, reward_source, config)
                    epochs_run += 1
                    start = time.perf_counter()
                    stopping = interrupt.signal_name is not None
                    checkpoint = (
                        stopping or learner.epoch % config.checkpoint_every == 0 or learner.epoch == config.num_epochs
                    )
                    if checkpoint or learner.epoch in candidates:
                        state = learner_state_dict(learner, reward_source, config.env_id)
                    if checkpoint:
                        save_checkpoint(checkpoint_path, state, keep_previous=True)
                    if learner.epoch in candidates:  # kept for the delivery (safeil.algos.delivery)
                        path = candidate_file(run_directory, learner.epoch)
                        path.parent.mkdir(exist_ok=True)
                        save_checkpoint(path, slim_policy_state(state))
                    metrics["time_checkpoint"] = time.perf_counter() - start
                    log.write(metrics)
                    if on_epoch is not None:
                        on_epoch(metrics)
                    if stopping:
                        raise RunInterrupted(str(interrupt.signal_name), learner.epoch, str(run_directory))
        finally:
            log.close()
            torch.set_num_threads(previous_threads)
        return learner
