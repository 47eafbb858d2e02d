"""The on-policy safe-RL trainer shared by TRPO-Lag, PPO-Lag, CPO, TRPO-PID, TRPO and PPO
(and, with a discriminator :class:`~safeil.rl.reward_source.RewardSource`, by the imitation learners).

One epoch (:func:`run_epoch`) reads as the sequence of its phases, each a function of explicit
arguments:

1. :func:`~safeil.rl.rollout.collect_rollout` - T x N environment steps with the current policy;
2. ``reward_source.rewards`` - the learning rewards (environment reward, or a discriminator's);
3. :func:`compute_advantages` - GAE for reward and for cost;
4. ``multiplier.update`` - lambda from the epoch's mean episode cost and the cost limit (Eq. 17);
5. ``policy_step.update`` - TRPO / PPO / CPO on the penalised advantages (Eq. 18);
6. :func:`update_critics` - reward and cost critics;
7. the returned metrics are logged by :func:`train`.

What learns (networks, optimisers, multiplier, normaliser, RNG) and what a checkpoint holds of it is the
:class:`~safeil.algos.learner.Learner` of ``safeil.algos.learner``; the run directory is ``safeil.algos.runs``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from safeil._threads import torch_threads
from safeil.algos.config import OnPolicyConfig, config_from_dict, config_to_dict
from safeil.algos.interrupts import RunInterrupted, deferred_interrupts
from safeil.algos.learner import (
    CHECKPOINT_FORMAT,
    Learner,
    build_cost_target,
    build_learner,
    build_learner_for,
    build_multiplier,
    build_policy_step,
    learner_state_dict,
    load_learner_state,
)
from safeil.algos.policy_files import slim_policy_state
from safeil.algos.run_lock import run_directory_lock
from safeil.algos.runs import (
    CHECKPOINT_FILE,
    CONFIG_FILE,
    PROGRESS_ROW_KEY,
    ProgressLog,
    candidate_file,
    load_resume_checkpoint,
    save_checkpoint,
    start_or_resume,
)
from safeil.envs.protocol import SafeVectorEnv
from safeil.rl.confidence import candidate_epochs
from safeil.rl.critic import update_critic
from safeil.rl.gae import generalized_advantage_estimation
from safeil.rl.networks import PolicySnapshot, ValueNetwork
from safeil.rl.policy_step import PolicyBatch, penalized_advantages
from safeil.rl.reward_source import EnvironmentReward, RewardSource
from safeil.rl.rollout import Rollout, collect_rollout

__all__ = [
    # The learner and its checkpoint state live in safeil.algos.learner; re-exported as the trainer's parts.
    "CHECKPOINT_FORMAT",
    "Advantages",
    "Learner",
    "build_cost_target",
    "build_learner",
    "build_learner_for",
    "build_multiplier",
    "build_policy_step",
    "compute_advantages",
    "episode_statistics",
    "epoch_seed",
    "learner_state_dict",
    "load_learner_state",
    "make_policy_batch",
    "run_epoch",
    "save_epoch_state",
    "state_values",
    "train",
    "update_critics",
]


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


def update_critics(
    learner: Learner, observations: torch.Tensor, advantages: Advantages, config: OnPolicyConfig
) -> tuple[dict[str, float], dict[str, float]]:
    """Regress the reward critic, then the cost critic, on their lambda-returns; their metrics, in that order."""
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
    return reward_critic_metrics, cost_critic_metrics


@contextmanager
def _timed(timings: dict[str, float], name: str) -> Iterator[None]:
    """Record the wall time of the block as ``timings[name]``."""
    start = time.perf_counter()
    yield
    timings[name] = time.perf_counter() - start


def run_epoch(
    learner: Learner, env: SafeVectorEnv, reward_source: RewardSource, config: OnPolicyConfig
) -> dict[str, float]:
    """One epoch of training; returns the metrics of the epoch (the row of ``progress.csv``)."""
    epoch_start = time.perf_counter()
    timings: dict[str, float] = {}
    with _timed(timings, "time_rollout"):
        rollout = collect_rollout(
            env,
            PolicySnapshot(learner.policy),
            learner.normalizer,
            config.steps_per_env,
            seed=epoch_seed(config.seed, learner.epoch),
            rng=learner.rng,
            update_normalizer=config.normalize_observations,
        )
    with _timed(timings, "time_reward"):
        learning_rewards, reward_metrics = reward_source.rewards(rollout, learner.rng)
    with _timed(timings, "time_advantages"):
        advantages = compute_advantages(rollout, learning_rewards, learner.reward_critic, learner.cost_critic, config)
        mean_return, mean_cost, mean_length = episode_statistics(rollout)
    cost_target = learner.cost_target.update(rollout.episode_costs)
    multiplier = learner.multiplier.update(mean_cost, cost_target)
    with _timed(timings, "time_policy"):
        batch = make_policy_batch(rollout, advantages, multiplier, mean_cost, mean_length, cost_target, config)
        policy_metrics = learner.policy_step.update(learner.policy, batch, learner.rng)
    with _timed(timings, "time_critic"):
        reward_critic_metrics, cost_critic_metrics = update_critics(learner, batch.observations, advantages, config)
    learner.epoch += 1
    learner.total_env_steps += rollout.num_steps
    learner.cumulative_cost += float(rollout.costs.sum())
    timings["time_epoch"] = time.perf_counter() - epoch_start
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
    metrics.update(_timing_metrics(timings, rollout))
    return metrics


def _timing_metrics(timings: dict[str, float], rollout: Rollout) -> dict[str, float]:
    """The epoch's wall times by phase (``time_env``: inside the environment), and its throughput."""
    return {
        "time_rollout": timings["time_rollout"],
        "time_env": rollout.env_seconds,
        "time_reward": timings["time_reward"],
        "time_advantages": timings["time_advantages"],
        "time_policy": timings["time_policy"],
        "time_critic": timings["time_critic"],
        "time_epoch": timings["time_epoch"],
        "steps_per_second": rollout.num_steps / timings["time_epoch"],
    }


def save_epoch_state(
    learner: Learner,
    reward_source: RewardSource,
    config: OnPolicyConfig,
    run_directory: Path,
    candidates: set[int],
    stopping: bool,
    row: dict[str, float],
) -> None:
    """After an epoch: checkpoint when one is due (every ``config.checkpoint_every`` epochs, after the last
    epoch, and before a stop), and keep the policy of a candidate epoch for the delivery
    (``safeil.algos.delivery``). The checkpoint holds the epoch's ``progress.csv`` ``row`` too, written
    after it: a run killed between the two gets that row back on resume (:class:`ProgressLog`)."""
    due = stopping or learner.epoch % config.checkpoint_every == 0 or learner.epoch == config.num_epochs
    candidate = learner.epoch in candidates
    if not (due or candidate):
        return
    state = learner_state_dict(learner, reward_source, config.env_id)
    if due:
        save_checkpoint(run_directory / CHECKPOINT_FILE, {**state, PROGRESS_ROW_KEY: dict(row)}, keep_previous=True)
    if candidate:
        path = candidate_file(run_directory, learner.epoch)
        path.parent.mkdir(exist_ok=True)
        save_checkpoint(path, slim_policy_state(state))


def _run_epochs(
    learner: Learner,
    env: SafeVectorEnv,
    reward_source: RewardSource,
    config: OnPolicyConfig,
    run_directory: Path,
    log: ProgressLog,
    on_epoch: Callable[[dict[str, float]], None] | None,
    max_epochs: int | None,
) -> None:
    """Epochs to the run's last (or ``max_epochs`` of them), each saved as due and logged; a stop signal
    ends the run once the epoch in progress is checkpointed (:class:`RunInterrupted`)."""
    candidates = set() if config.confidence is None else set(candidate_epochs(config.num_epochs, config.confidence))
    epochs_run = 0
    with deferred_interrupts() as interrupt:
        while learner.epoch < config.num_epochs and (max_epochs is None or epochs_run < max_epochs):
            metrics = run_epoch(learner, env, reward_source, config)
            epochs_run += 1
            start = time.perf_counter()
            stopping = interrupt.signal_name is not None
            metrics["time_checkpoint"] = math.nan  # not known until the checkpoint is written
            save_epoch_state(learner, reward_source, config, run_directory, candidates, stopping, metrics)
            metrics["time_checkpoint"] = time.perf_counter() - start
            log.write(metrics)
            if on_epoch is not None:
                on_epoch(metrics)
            if stopping:
                raise RunInterrupted(str(interrupt.signal_name), learner.epoch, str(run_directory))


def _read_config_record(data: dict[str, Any]) -> dict[str, Any]:
    return config_to_dict(config_from_dict(data))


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
        start_or_resume(run_directory, CONFIG_FILE, config_to_dict(config), _read_config_record, resume)
        checkpointed_row = None
        if resume:
            state = load_resume_checkpoint(run_directory)[0]
            load_learner_state(learner, reward_source, state)
            checkpointed_row = state.get(PROGRESS_ROW_KEY)  # absent from checkpoints written before it
        with torch_threads(config.torch_threads):
            if initialize is not None and not resume:
                # Under the run's thread count: multi-threaded reductions are not bit-reproducible, and a
                # behaviour-cloned start must be the same for the same seed.
                initialize(learner)
            log = ProgressLog(run_directory, learner.epoch, tensorboard=tensorboard, checkpointed_row=checkpointed_row)
            try:
                _run_epochs(learner, env, reward_source, config, run_directory, log, on_epoch, max_epochs)
            finally:
                log.close()
        return learner
