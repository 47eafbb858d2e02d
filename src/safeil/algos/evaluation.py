"""Evaluating a policy, and loading a trained one for evaluation or data collection."""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from safeil import _threads
from safeil._threads import EPISODE_TORCH_THREADS
from safeil.algos.config import config_from_json
from safeil.algos.evaluation_defaults import EVALUATION_SEED
from safeil.algos.runs import load_checkpoint, resolve_checkpoint
from safeil.envs.protocol import SafeVectorEnv
from safeil.rl.networks import GaussianPolicy, PolicySnapshot
from safeil.rl.normalization import ObservationNormalizer

PolicyFunction = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class EvaluationResult:
    """Per-episode undiscounted returns, costs and lengths ``[E]`` and their summary.

    Episodes are in the order they finished; ``sub_envs[e]`` is the sub-environment that played episode
    ``e`` (the first episode of sub-environment ``i`` has the evaluation seed plus ``i`` as its reset seed,
    the later ones follow from that sub-environment's own generator).
    """

    returns: np.ndarray
    costs: np.ndarray
    lengths: np.ndarray
    cost_limit: float
    sub_envs: np.ndarray

    @property
    def return_mean(self) -> float:
        return float(self.returns.mean())

    @property
    def return_std(self) -> float:
        return float(self.returns.std())

    @property
    def cost_mean(self) -> float:
        return float(self.costs.mean())

    @property
    def cost_std(self) -> float:
        return float(self.costs.std())

    @property
    def fraction_within_limit(self) -> float:
        """Fraction of episodes whose cost is <= the cost limit."""
        return float(np.mean(self.costs <= self.cost_limit))

    def summary(self) -> dict[str, float]:
        return {
            "episodes": float(self.returns.size),
            "return_mean": self.return_mean,
            "return_std": self.return_std,
            "cost_mean": self.cost_mean,
            "cost_std": self.cost_std,
            "fraction_within_limit": self.fraction_within_limit,
            "cost_limit": self.cost_limit,
        }


def evaluate_policy(
    env: SafeVectorEnv,
    policy: PolicyFunction,
    episodes: int,
    cost_limit: float,
    seed: int = EVALUATION_SEED,
    max_steps_per_episode: int = 100_000,
    torch_threads: int = EPISODE_TORCH_THREADS,
) -> EvaluationResult:
    """Run ``policy`` (raw observations ``[N, D]`` -> actions ``[N, A]``) for ``episodes`` episodes.

    Sub-environment i contributes its first ``quota_i`` episodes, with the quotas split as evenly as
    possible, so that short episodes are not over-represented (taking the first ``episodes``
    completions overall would favour them). The policy runs on ``torch_threads`` torch threads, whatever
    the process was given, so that the episodes are the same in any process (``safeil._threads``).
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if not (np.isfinite(cost_limit) and cost_limit >= 0):
        raise ValueError(f"cost_limit must be finite and >= 0, got {cost_limit}")
    num_envs = env.num_envs
    quotas = np.full(num_envs, episodes // num_envs) + (np.arange(num_envs) < episodes % num_envs)
    done_counts = np.zeros(num_envs, dtype=np.int64)
    episode_return = np.zeros(num_envs)
    episode_cost = np.zeros(num_envs)
    episode_length = np.zeros(num_envs, dtype=np.int64)
    returns: list[float] = []
    costs: list[float] = []
    lengths: list[int] = []
    sub_envs: list[int] = []
    low = np.asarray(env.single_action_space.low, dtype=np.float64)
    high = np.asarray(env.single_action_space.high, dtype=np.float64)
    observations = env.reset_batch(seed=seed)
    steps = 0
    with _threads.torch_threads(torch_threads):
        while (done_counts < quotas).any():
            step = env.step_batch(np.clip(policy(observations), low, high))
            episode_return += step.rewards
            episode_cost += step.costs
            episode_length += 1
            for index in np.flatnonzero(np.logical_or(step.terminated, step.truncated)):
                if done_counts[index] < quotas[index]:
                    returns.append(float(episode_return[index]))
                    costs.append(float(episode_cost[index]))
                    lengths.append(int(episode_length[index]))
                    sub_envs.append(int(index))
                    done_counts[index] += 1
                episode_return[index] = episode_cost[index] = 0.0
                episode_length[index] = 0
            observations = step.observations
            steps += 1
            if steps > max_steps_per_episode * int(quotas.max()):
                raise RuntimeError(f"evaluation did not finish {episodes} episodes in {steps} steps")
    return EvaluationResult(
        np.array(returns),
        np.array(costs),
        np.array(lengths, dtype=np.int64),
        cost_limit,
        np.array(sub_envs, dtype=np.int64),
    )


EPISODES_CSV_COLUMNS = ("episode", "sub_env", "sub_env_episode", "return", "cost", "length", "within_limit")
"""Columns of :func:`episodes_csv`, one row per evaluation episode."""


def episodes_csv(result: EvaluationResult) -> str:
    """The per-episode table of ``result`` as CSV text (header :data:`EPISODES_CSV_COLUMNS`), episodes in
    the order they finished; ``sub_env_episode`` counts each sub-environment's episodes from 0, and
    returns and costs keep full float precision."""
    text = io.StringIO(newline="")
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(EPISODES_CSV_COLUMNS)
    counts: dict[int, int] = {}
    for episode, (sub_env, episode_return, cost, length) in enumerate(
        zip(
            result.sub_envs.tolist(),
            result.returns.tolist(),
            result.costs.tolist(),
            result.lengths.tolist(),
            strict=True,
        )
    ):
        writer.writerow(
            [episode, sub_env, counts.get(sub_env, 0), episode_return, cost, length, int(cost <= result.cost_limit)]
        )
        counts[sub_env] = counts.get(sub_env, 0) + 1
    return text.getvalue()


@dataclass(frozen=True)
class PolicyMetadata:
    """What a checkpoint says about its policy."""

    env_id: str
    observation_dim: int
    action_dim: int
    action_low: tuple[float, ...]
    action_high: tuple[float, ...]
    algorithm: str
    cost_limit: float
    epoch: int
    total_env_steps: int
    checkpoint: Path


class LoadedPolicy:
    """A trained policy as a function of raw observations ``[N, D]`` (or ``[D]``) to actions.

    Applies the saved observation normalisation, then returns the mean action (``deterministic``)
    or a Gaussian sample drawn from ``rng``, clipped to the action bounds.
    """

    def __init__(
        self,
        policy: GaussianPolicy,
        normalizer: ObservationNormalizer,
        metadata: PolicyMetadata,
        deterministic: bool = True,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.snapshot = PolicySnapshot(policy)
        self.normalizer = normalizer
        self.metadata = metadata
        self.deterministic = deterministic
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.low = np.asarray(metadata.action_low, dtype=np.float64)
        self.high = np.asarray(metadata.action_high, dtype=np.float64)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        observations = np.asarray(observations, dtype=np.float64)
        single = observations.ndim == 1
        batch = observations[None] if single else observations
        if batch.shape[-1] != self.metadata.observation_dim:
            raise ValueError(
                f"observations have dimension {batch.shape[-1]}, the policy expects "
                f"{self.metadata.observation_dim} ({self.metadata.env_id})"
            )
        normalized = self.normalizer.normalize(batch)
        if self.deterministic:
            actions = self.snapshot.mean(normalized)
        else:
            actions = self.snapshot.sample(normalized, self.rng)
        actions = np.clip(actions, self.low, self.high)
        return actions[0] if single else actions


def load_policy(
    path: str | Path, deterministic: bool = True, rng: np.random.Generator | None = None
) -> tuple[LoadedPolicy, PolicyMetadata]:
    """Load the policy of a run directory or checkpoint file.

    Returns:
        ``(policy, metadata)``: ``policy(observations) -> actions`` on raw observations, and the
        environment id, dimensions, algorithm and training progress of the checkpoint.
    """
    checkpoint = resolve_checkpoint(Path(path))
    state = load_checkpoint(checkpoint)
    info = state["metadata"]
    config = config_from_json(info["config"])
    metadata = PolicyMetadata(
        env_id=str(info["env_id"]),
        observation_dim=int(info["observation_dim"]),
        action_dim=int(info["action_dim"]),
        action_low=tuple(float(x) for x in info["action_low"]),
        action_high=tuple(float(x) for x in info["action_high"]),
        algorithm=str(info["algorithm"]),
        cost_limit=float(info["cost_limit"]),
        epoch=int(state["epoch"]),
        total_env_steps=int(state["total_env_steps"]),
        checkpoint=checkpoint,
    )
    policy = GaussianPolicy(
        metadata.observation_dim,
        metadata.action_dim,
        config.hidden_sizes,
        config.activation,
        config.log_std_init,
    )
    policy.load_state_dict(state["policy"])
    normalizer = ObservationNormalizer(metadata.observation_dim, clip=config.observation_clip)
    normalizer.load_state_dict(state["normalizer"])
    with torch.no_grad():
        return LoadedPolicy(policy, normalizer, metadata, deterministic, rng), metadata
