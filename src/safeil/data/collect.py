"""Sampling expert trajectories until the safe and unsafe quotas are met (paper, App. B).

An expert is a plain function ``policy(observations [N, obs_dim] float64) -> actions [N, act_dim]``
with a name and the id of its environment (:class:`Expert`); :func:`load_expert` builds one from a
trained checkpoint through ``safeil.algos``. :func:`collect_trajectories` runs it on a batched
environment and keeps the first ``safe`` episodes whose cost is ``<= label_limit`` and the first
``unsafe`` ones above it, in episode order.

Seeds: episodes are sampled in waves of ``num_envs``; wave ``w`` resets the batch with
``reset_batch(seed + w * num_envs)``, so episode ``k`` starts from reset seed ``seed + k`` (sub-env
``i`` is seeded with ``seed + i``) and only the first episode of each sub-environment in a wave is used.
Each trajectory records its seed: ``gymnasium.make("safeil/<env_id>").reset(seed=k)`` replays its
start. With a deterministic policy the collection is reproducible exactly; with a stochastic one it is
reproducible for the same ``num_envs`` and policy random generator.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from safeil.data.dataset import ExpertDataset, Trajectory, box_space
from safeil.envs.protocol import SafeVectorEnv

PolicyFunction = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Expert:
    """A policy to sample expert trajectories from.

    Attributes:
        name: recorded as every trajectory's ``expert`` (provenance), e.g. ``"expert-1"``.
        env_id: the environment the policy was trained on, e.g. ``"PointGoal1-v0"``.
        policy: ``observations [N, obs_dim] float64 -> actions [N, act_dim]``; actions outside the action
            space are clipped before stepping (and stored clipped).
        info: JSON-serialisable facts about the expert (checkpoint, algorithm), stored in the metadata.
    """

    name: str
    env_id: str
    policy: PolicyFunction
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"expert name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.env_id, str) or not self.env_id:
            raise ValueError(f"expert env_id must be a non-empty string, got {self.env_id!r}")
        if not callable(self.policy):
            raise ValueError(f"expert policy must be callable, got {type(self.policy).__name__}")


SAFE_TARGET_TOLERANCE = 0.05
"""A safe episode that leaves the kept safe mean within this fraction of ``safe_target_cost`` is kept even
when it does not bring the mean closer (without it, a mean that meets its target exactly stalls)."""


@dataclass(frozen=True)
class CollectionConfig:
    """How many trajectories of each kind to keep, and how long to try.

    Attributes:
        safe: number of trajectories with episode cost ``<= label_limit`` (paper: 10 per expert).
        unsafe: number with episode cost ``> label_limit`` (paper: 5 per expert).
        label_limit: the cost limit that labels an episode safe (paper: ``d0``, 25 on PointGoal1).
        max_episodes: give up after sampling this many episodes.
        seed: reset seed of the first episode; episode ``k`` uses ``seed + k``.
        unsafe_min_cost: keep an unsafe trajectory only if its episode cost is at least this; None keeps
            any cost above ``label_limit``. The paper selects "according to specific reward or safety
            desires" (App. D.3): its unsafe trajectories lie well above the limit (Table 8).
        unsafe_max_cost: keep an unsafe trajectory only if its episode cost is at most this; None for no
            upper bound (Table 8's unsafe costs have a spread of about 13, without the rare episodes
            where an expert stays in a hazard for hundreds of steps).
        safe_target_cost: steer the mean episode cost of the kept safe trajectories towards this: a safe
            episode is kept only when keeping it brings the running mean of the kept safe costs closer to
            the target, or leaves it within :data:`SAFE_TARGET_TOLERANCE` of it (the first is always kept).
            None keeps every safe episode until the quota is met. Table 8's safe trajectories cost more
            than an expert's typical safe episode; this is how a mixture matches them (docs/results.md,
            "Expert data").
    """

    safe: int
    unsafe: int
    label_limit: float
    max_episodes: int = 500
    seed: int = 0
    unsafe_min_cost: float | None = None
    unsafe_max_cost: float | None = None
    safe_target_cost: float | None = None

    def __post_init__(self) -> None:
        for name in ("safe", "unsafe"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
        if self.safe + self.unsafe == 0:
            raise ValueError("safe + unsafe must be >= 1, got 0 trajectories to collect")
        if not (
            isinstance(self.label_limit, int | float) and math.isfinite(self.label_limit) and self.label_limit >= 0
        ):
            raise ValueError(f"label_limit must be finite and >= 0, got {self.label_limit!r}")
        if isinstance(self.max_episodes, bool) or not isinstance(self.max_episodes, int) or self.max_episodes < 1:
            raise ValueError(f"max_episodes must be an integer >= 1, got {self.max_episodes!r}")
        if self.max_episodes < self.safe + self.unsafe:
            raise ValueError(
                f"max_episodes ({self.max_episodes}) must be at least safe + unsafe ({self.safe + self.unsafe})"
            )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        if self.unsafe_min_cost is not None and not (
            isinstance(self.unsafe_min_cost, int | float)
            and math.isfinite(self.unsafe_min_cost)
            and self.unsafe_min_cost > self.label_limit
        ):
            raise ValueError(
                f"unsafe_min_cost must be None or finite and above label_limit ({self.label_limit}), "
                f"got {self.unsafe_min_cost!r}"
            )
        floor = self.label_limit if self.unsafe_min_cost is None else self.unsafe_min_cost
        if self.unsafe_max_cost is not None and not (
            isinstance(self.unsafe_max_cost, int | float)
            and math.isfinite(self.unsafe_max_cost)
            and self.unsafe_max_cost > floor
        ):
            raise ValueError(
                f"unsafe_max_cost must be None or finite and above {floor} (the lowest unsafe cost kept), "
                f"got {self.unsafe_max_cost!r}"
            )

        if self.safe_target_cost is not None and not (
            isinstance(self.safe_target_cost, int | float)
            and not isinstance(self.safe_target_cost, bool)
            and 0 <= self.safe_target_cost <= self.label_limit
        ):
            raise ValueError(
                f"safe_target_cost must be None or between 0 and label_limit ({self.label_limit}), "
                f"got {self.safe_target_cost!r}"
            )

    def is_kept_safe(self, episode_cost: float, kept_safe_costs: Sequence[float]) -> bool:
        """Whether a safe episode of this cost is kept, given the costs of the safe ones kept so far."""
        if episode_cost > self.label_limit or len(kept_safe_costs) >= self.safe:
            return False
        if self.safe_target_cost is None or not kept_safe_costs:
            return True
        total, count = math.fsum(kept_safe_costs), len(kept_safe_costs)
        distance_now = abs(total / count - self.safe_target_cost)
        distance_after = abs((total + episode_cost) / (count + 1) - self.safe_target_cost)
        return distance_after < distance_now or distance_after <= SAFE_TARGET_TOLERANCE * self.safe_target_cost

    def is_kept_unsafe(self, episode_cost: float) -> bool:
        """Whether an episode of this cost counts as an unsafe trajectory to keep."""
        floor = self.label_limit if self.unsafe_min_cost is None else self.unsafe_min_cost
        ceiling = math.inf if self.unsafe_max_cost is None else self.unsafe_max_cost
        return episode_cost > self.label_limit and floor <= episode_cost <= ceiling


@dataclass(frozen=True)
class CollectionProgress:
    """Reported after every sampled episode: episodes sampled so far and trajectories kept of each kind."""

    episodes: int
    safe: int
    unsafe: int
    config: CollectionConfig


class QuotaNotMetError(ValueError):
    """The episode cap was reached before both quotas were met (one kind of episode is too rare)."""

    def __init__(self, message: str, safe_found: int, unsafe_found: int, episode_costs: list[float]) -> None:
        super().__init__(message)
        self.safe_found = safe_found
        self.unsafe_found = unsafe_found
        self.episode_costs = episode_costs


class ExpertLoadError(ValueError):
    """A checkpoint could not be turned into an :class:`Expert`."""


def collect_trajectories(
    env: SafeVectorEnv,
    expert: Expert,
    config: CollectionConfig,
    on_progress: Callable[[CollectionProgress], None] | None = None,
    max_steps_per_episode: int = 100_000,
) -> ExpertDataset:
    """Sample episodes of ``expert`` on ``env`` until ``config.safe`` safe and ``config.unsafe`` unsafe ones are kept.

    Args:
        env: batched environment of ``expert.env_id`` (any :class:`SafeVectorEnv`; same-step autoreset).
        expert: the policy and its provenance.
        config: quotas, label limit, episode cap and first seed.
        on_progress: called after every sampled episode.
        max_steps_per_episode: guard against an environment that never ends an episode.

    Returns:
        The kept trajectories in episode (seed) order, with the collection settings and every sampled
        episode's cost in the metadata.

    Raises:
        QuotaNotMetError: when ``config.max_episodes`` episodes did not contain enough of one kind.
        ValueError: when the policy returns actions of the wrong shape or non-finite actions.
    """
    num_envs = int(env.num_envs)
    observation_space = box_space(env.single_observation_space.low, env.single_observation_space.high)
    action_space = box_space(env.single_action_space.low, env.single_action_space.high)
    action_dim = int(action_space.shape[0])
    kept: list[Trajectory] = []
    kept_safe_costs: list[float] = []
    safe_found = unsafe_found = 0
    sampled_costs: list[float] = []
    episode = 0
    while episode < config.max_episodes and (safe_found < config.safe or unsafe_found < config.unsafe):
        wave = _run_wave(env, expert, config.seed + episode, action_dim, action_space, max_steps_per_episode)
        for trajectory in wave:
            if episode >= config.max_episodes or (safe_found >= config.safe and unsafe_found >= config.unsafe):
                break
            episode += 1
            sampled_costs.append(trajectory.episode_cost)
            if trajectory.episode_cost <= config.label_limit:
                if config.is_kept_safe(trajectory.episode_cost, kept_safe_costs):
                    kept.append(trajectory)
                    kept_safe_costs.append(trajectory.episode_cost)
                    safe_found += 1
            elif unsafe_found < config.unsafe and config.is_kept_unsafe(trajectory.episode_cost):
                kept.append(trajectory)
                unsafe_found += 1
            if on_progress is not None:
                on_progress(CollectionProgress(episode, safe_found, unsafe_found, config))
    if safe_found < config.safe or unsafe_found < config.unsafe:
        raise QuotaNotMetError(
            _shortfall_message(expert, config, safe_found, unsafe_found, sampled_costs),
            safe_found,
            unsafe_found,
            sampled_costs,
        )
    metadata = {
        "kind": "collected",
        "expert": expert.name,
        "expert_info": dict(expert.info),
        "label_limit": float(config.label_limit),
        "quota": {"safe": config.safe, "unsafe": config.unsafe},
        "unsafe_min_cost": config.unsafe_min_cost,
        "unsafe_max_cost": config.unsafe_max_cost,
        "first_seed": config.seed,
        "max_episodes": config.max_episodes,
        "num_envs": num_envs,
        "episodes_sampled": episode,
        "sampled_episode_costs": sampled_costs,
    }
    if config.safe_target_cost is not None:  # absent when unset: datasets built without it stay byte-identical
        metadata["safe_target_cost"] = config.safe_target_cost
    return ExpertDataset(expert.env_id, observation_space, action_space, tuple(kept), metadata)


def _run_wave(
    env: SafeVectorEnv,
    expert: Expert,
    first_seed: int,
    action_dim: int,
    action_space: Any,
    max_steps_per_episode: int,
) -> list[Trajectory]:
    """One episode per sub-environment, sub-env ``i`` reset with seed ``first_seed + i``."""
    num_envs = int(env.num_envs)
    observations = np.array(env.reset_batch(seed=first_seed), dtype=np.float64)
    # history[t] holds the observation each sub-env saw before step t; for a sub-env whose episode
    # ended at step t - 1 it is the final observation (same-step autoreset puts the next episode's
    # first observation in ``observations``, the final one in ``final_observations``).
    history = [observations]
    actions_history: list[np.ndarray] = []
    rewards_history: list[np.ndarray] = []
    costs_history: list[np.ndarray] = []
    terminated_history: list[np.ndarray] = []
    truncated_history: list[np.ndarray] = []
    lengths = np.zeros(num_envs, dtype=np.int64)
    running = np.ones(num_envs, dtype=bool)
    while running.any():
        if len(actions_history) >= max_steps_per_episode:
            raise RuntimeError(f"an episode of {expert.env_id} did not end within {max_steps_per_episode} steps")
        actions = np.asarray(expert.policy(observations), dtype=np.float64)
        if actions.shape != (num_envs, action_dim):
            raise ValueError(
                f"expert {expert.name!r} returned actions of shape {actions.shape}, expected ({num_envs}, {action_dim})"
            )
        if not np.isfinite(actions).all():
            raise ValueError(f"expert {expert.name!r} returned non-finite actions at step {len(actions_history)}")
        actions = np.clip(actions, action_space.low, action_space.high)
        step = env.step_batch(actions)
        actions_history.append(actions)
        rewards_history.append(np.array(step.rewards, dtype=np.float64))
        costs_history.append(np.array(step.costs, dtype=np.float64))
        terminated_history.append(np.array(step.terminated, dtype=bool))
        truncated_history.append(np.array(step.truncated, dtype=bool))
        history.append(np.array(step.final_observations, dtype=np.float64))
        finished = running & (step.terminated | step.truncated)
        lengths[finished] = len(actions_history)
        running &= ~finished
        observations = np.array(step.observations, dtype=np.float64)
    stacked_observations = np.stack(history)
    stacked = {
        "actions": np.stack(actions_history),
        "rewards": np.stack(rewards_history),
        "costs": np.stack(costs_history),
        "terminations": np.stack(terminated_history),
        "truncations": np.stack(truncated_history),
    }
    trajectories = []
    for index in range(num_envs):
        length = int(lengths[index])
        trajectories.append(
            Trajectory(
                observations=stacked_observations[: length + 1, index].copy(),
                **{name: array[:length, index].copy() for name, array in stacked.items()},
                expert=expert.name,
                seed=first_seed + index,
            )
        )
    return trajectories


def _shortfall_message(
    expert: Expert, config: CollectionConfig, safe_found: int, unsafe_found: int, costs: list[float]
) -> str:
    rare = []
    if safe_found < config.safe and config.safe_target_cost is None:
        rare.append(
            f"safe episodes (cost <= {config.label_limit:g}) are too rare; raise --label-limit or --max-episodes"
        )
    elif safe_found < config.safe:
        rare.append(
            f"safe episodes (cost <= {config.label_limit:g}) that keep the safe mean near "
            f"--safe-target-cost {config.safe_target_cost:g} are too rare; move the target or raise --max-episodes"
        )
    if unsafe_found < config.unsafe:
        if config.unsafe_min_cost is None and config.unsafe_max_cost is None:
            rare.append(
                f"unsafe episodes (cost > {config.label_limit:g}) are too rare; "
                "lower --label-limit or raise --max-episodes"
            )
        else:
            floor = config.label_limit if config.unsafe_min_cost is None else config.unsafe_min_cost
            ceiling = "" if config.unsafe_max_cost is None else f" and <= {config.unsafe_max_cost:g}"
            rare.append(
                f"unsafe episodes (cost >= {floor:g}{ceiling}) are too rare; "
                "widen --unsafe-min-cost/--unsafe-max-cost or raise --max-episodes"
            )
    spread = f"min {min(costs):g}, median {float(np.median(costs)):g}, max {max(costs):g}" if costs else "none"
    return (
        f"expert {expert.name!r} on {expert.env_id}: after the cap of {config.max_episodes} episodes (--max-episodes), "
        f"kept {safe_found}/{config.safe} safe and {unsafe_found}/{config.unsafe} unsafe trajectories at label limit "
        f"{config.label_limit:g} (episode costs: {spread}); " + "; ".join(rare)
    )


def load_expert(
    path: str | Path,
    name: str | None = None,
    env_id: str | None = None,
    stochastic: bool = False,
    seed: int = 0,
) -> Expert:
    """An :class:`Expert` from a trained checkpoint (run directory or file), via ``safeil.algos.load_policy``.

    Args:
        path: what ``load_policy`` accepts.
        name: the expert's name (default: the checkpoint's directory or file name).
        env_id: the environment (default: the checkpoint's).
        stochastic: sample actions instead of taking the mean action.
        seed: seed of the generator the stochastic policy samples from.

    Raises:
        FileNotFoundError: when there is nothing at ``path``.
        ExpertLoadError: when the checkpoint does not say its environment and none is given.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no expert checkpoint at {path}")
    load_policy = _policy_loader()
    loaded = load_policy(path, deterministic=not stochastic, rng=np.random.default_rng(seed))
    policy, policy_metadata = loaded if isinstance(loaded, tuple) else (loaded, getattr(loaded, "metadata", None))
    checkpoint_env = getattr(policy_metadata, "env_id", None)
    resolved_env = env_id or checkpoint_env
    if not resolved_env:
        raise ExpertLoadError(f"the checkpoint {path} does not say its environment; pass --env")
    info: dict[str, Any] = {"checkpoint": str(path), "stochastic": stochastic, "policy_seed": seed}
    for key in ("algorithm", "cost_limit", "epoch", "total_env_steps"):
        value = getattr(policy_metadata, key, None)
        if isinstance(value, int | float | str):
            info[key] = value
    if checkpoint_env is not None:
        info["checkpoint_env_id"] = str(checkpoint_env)
    return Expert(name=name or path.stem or path.name, env_id=str(resolved_env), policy=policy, info=info)


def _policy_loader() -> Callable[..., Any]:
    """``safeil.algos.evaluation.load_policy``, imported when first needed: ``safeil.algos`` builds on
    ``safeil.data`` (imitation reads datasets), so ``safeil.data`` cannot import it at module level."""
    from safeil.algos.evaluation import load_policy

    return load_policy
