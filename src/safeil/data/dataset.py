"""Expert trajectories in memory: :class:`Trajectory` and :class:`ExpertDataset`, validated on creation.

A trajectory of ``T`` steps holds ``T + 1`` observations (the last one is the observation the episode
ended in, as in Minari) and ``T`` actions, rewards, costs, terminations and truncations. Its episode
return and cost are the sums of its rewards and costs. Whether it is "safe" is not stored: it is
``episode_cost <= d0`` for whichever limit ``d0`` the reader cares about (the imitation learners never
look at it; the 2IWIL baseline keeps the trajectories of :func:`filter_by_episode_cost`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from safeil.data.errors import (
    BoundsError,
    DatasetError,
    EmptyDatasetError,
    EnvironmentMismatchError,
    LengthError,
    MetadataError,
    NonFiniteError,
    SchemaError,
    ShapeError,
)

ARRAY_NAMES = ("observations", "actions", "rewards", "costs", "terminations", "truncations")
"""The arrays of a trajectory, in the order in which they enter its checksum."""

ARRAY_DTYPES: dict[str, np.dtype] = {
    "observations": np.dtype(np.float64),
    "actions": np.dtype(np.float64),
    "rewards": np.dtype(np.float64),
    "costs": np.dtype(np.float64),
    "terminations": np.dtype(np.bool_),
    "truncations": np.dtype(np.bool_),
}


@dataclass(frozen=True)
class Trajectory:
    """One expert episode of ``T >= 1`` steps.

    Attributes:
        observations: ``[T + 1, obs_dim]`` float64; row ``t`` is the observation the action of step ``t``
            was chosen in, row ``T`` the observation the episode ended in.
        actions: ``[T, act_dim]`` float64, the actions sent to the environment (within its bounds).
        rewards: ``[T]`` float64.
        costs: ``[T]`` float64, the per-step constraint signal (>= 0; 0/1 on the Safety Gym tasks).
        terminations: ``[T]`` bool; only the last step may be True.
        truncations: ``[T]`` bool; only the last step may be True; the last step is terminated or truncated.
        expert: name of the expert that produced the trajectory (provenance).
        seed: the environment reset seed of the episode (``gymnasium.make(...).reset(seed=seed)`` replays
            its start), or None when unknown (imported data).
    """

    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    costs: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    expert: str
    seed: int | None = None

    @property
    def length(self) -> int:
        """Number of steps ``T``."""
        return int(self.actions.shape[0])

    @property
    def episode_return(self) -> float:
        """Undiscounted sum of the rewards."""
        return float(np.sum(self.rewards))

    @property
    def episode_cost(self) -> float:
        """Undiscounted sum of the costs (the quantity the cost limit ``d0`` bounds)."""
        return float(np.sum(self.costs))

    def arrays(self) -> dict[str, np.ndarray]:
        """The six arrays by name, in :data:`ARRAY_NAMES` order."""
        return {name: getattr(self, name) for name in ARRAY_NAMES}


def box_space(low: np.ndarray, high: np.ndarray) -> gym.spaces.Box:
    """A float64 ``Box`` with the given per-component bounds (``[D]`` each; may be infinite)."""
    return gym.spaces.Box(low=np.asarray(low, np.float64), high=np.asarray(high, np.float64), dtype=np.float64)


def spaces_equal(first: gym.spaces.Box, second: gym.spaces.Box) -> bool:
    """Same shape, dtype and bounds (infinite bounds compare equal to each other)."""
    return (
        first.shape == second.shape
        and np.dtype(first.dtype) == np.dtype(second.dtype)
        and bool(np.array_equal(first.low, second.low))
        and bool(np.array_equal(first.high, second.high))
    )


@dataclass(frozen=True)
class ExpertDataset:
    """A validated collection of expert trajectories of one environment.

    Creating one checks every trajectory (dtypes, shapes against the spaces, consistent lengths,
    finite values, values within the spaces' bounds, end-of-episode flags) and raises a
    :class:`~safeil.data.errors.DatasetError` subclass naming the trajectory and the problem.

    Attributes:
        env_id: the environment, e.g. ``"PointGoal1-v0"``.
        observation_space: float64 ``Box`` of shape ``[obs_dim]``.
        action_space: float64 ``Box`` of shape ``[act_dim]``.
        trajectories: at least one trajectory.
        metadata: JSON-serialisable description of how the dataset was made (collection settings,
            label limit, merged sources); never read by the learners.
    """

    env_id: str
    observation_space: gym.spaces.Box
    action_space: gym.spaces.Box
    trajectories: tuple[Trajectory, ...]
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.env_id, str) or not self.env_id:
            raise SchemaError(f"env_id must be a non-empty string, got {self.env_id!r}")
        for name in ("observation_space", "action_space"):
            space = getattr(self, name)
            if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
                raise SchemaError(f"{name} must be a one-dimensional gymnasium Box, got {space!r}")
            if np.dtype(space.dtype) != np.float64:
                raise SchemaError(f"{name} must have dtype float64, got {space.dtype}")
        if not isinstance(self.trajectories, tuple):
            object.__setattr__(self, "trajectories", tuple(self.trajectories))
        if len(self.trajectories) == 0:
            raise EmptyDatasetError("the dataset has no trajectories")
        try:
            json.dumps(dict(self.metadata), allow_nan=False, sort_keys=True)
        except (TypeError, ValueError) as error:
            raise SchemaError(f"metadata must be JSON-serialisable without NaN/inf ({error})") from error
        for index, trajectory in enumerate(self.trajectories):
            try:
                validate_trajectory(trajectory, self.observation_space, self.action_space)
            except DatasetError as error:
                raise error.located(trajectory=str(index)) from None

    @property
    def num_trajectories(self) -> int:
        return len(self.trajectories)

    @property
    def observation_dim(self) -> int:
        return int(self.observation_space.shape[0])

    @property
    def action_dim(self) -> int:
        return int(self.action_space.shape[0])

    @property
    def num_steps(self) -> int:
        """Total number of state-action pairs."""
        return sum(trajectory.length for trajectory in self.trajectories)

    def episode_returns(self) -> np.ndarray:
        """``[num_trajectories]`` float64 episode returns."""
        return np.array([trajectory.episode_return for trajectory in self.trajectories], dtype=np.float64)

    def episode_costs(self) -> np.ndarray:
        """``[num_trajectories]`` float64 episode costs."""
        return np.array([trajectory.episode_cost for trajectory in self.trajectories], dtype=np.float64)

    def experts(self) -> list[str]:
        """The expert of each trajectory, in order."""
        return [trajectory.expert for trajectory in self.trajectories]

    def state_action_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """Every (observation, action) pair of every trajectory, for the discriminator.

        Returns:
            ``(observations [M, obs_dim], actions [M, act_dim])`` with ``M = num_steps``; the final
            observation of each trajectory (which has no action) is left out.
        """
        observations = np.concatenate([trajectory.observations[:-1] for trajectory in self.trajectories])
        actions = np.concatenate([trajectory.actions for trajectory in self.trajectories])
        return observations, actions

    def check_environment(
        self, env_id: str | None, observation_space: gym.spaces.Box, action_space: gym.spaces.Box
    ) -> None:
        """Raise :class:`EnvironmentMismatchError` unless the dataset fits this environment.

        Args:
            env_id: the environment's id (not compared when None).
            observation_space: its single-environment observation space.
            action_space: its single-environment action space.
        """
        if env_id is not None and env_id.removeprefix("safeil/") != self.env_id.removeprefix("safeil/"):
            raise EnvironmentMismatchError(f"the dataset was recorded on {self.env_id!r}, not on {env_id!r}")
        for name, expected, actual in (
            ("observation", observation_space, self.observation_space),
            ("action", action_space, self.action_space),
        ):
            if not spaces_equal(box_space(expected.low, expected.high), actual):
                raise EnvironmentMismatchError(
                    f"the dataset's {name} space {actual} differs from the environment's {expected}"
                )


def validate_trajectory(
    trajectory: Trajectory, observation_space: gym.spaces.Box, action_space: gym.spaces.Box
) -> None:
    """Check one trajectory against the spaces; raise the specific :class:`DatasetError` subclass."""
    if not isinstance(trajectory, Trajectory):
        raise SchemaError(f"expected a Trajectory, got {type(trajectory).__name__}")
    if not isinstance(trajectory.expert, str) or not trajectory.expert:
        raise MetadataError(f"expert must be a non-empty string, got {trajectory.expert!r}")
    if trajectory.seed is not None and (
        isinstance(trajectory.seed, bool) or not isinstance(trajectory.seed, int | np.integer) or trajectory.seed < 0
    ):
        raise MetadataError(f"seed must be None or an integer >= 0, got {trajectory.seed!r}")
    arrays = trajectory.arrays()
    for name, array in arrays.items():
        if not isinstance(array, np.ndarray):
            raise SchemaError(f"{name} must be a numpy array, got {type(array).__name__}")
        if array.dtype != ARRAY_DTYPES[name]:
            raise SchemaError(f"{name} must have dtype {ARRAY_DTYPES[name]}, got {array.dtype}")
        expected_ndim = 2 if name in ("observations", "actions") else 1
        if array.ndim != expected_ndim:
            raise ShapeError(f"{name} must have {expected_ndim} dimension(s), got shape {array.shape}")
    observation_dim, action_dim = int(observation_space.shape[0]), int(action_space.shape[0])
    if arrays["observations"].shape[1] != observation_dim:
        raise ShapeError(
            f"observations have dimension {arrays['observations'].shape[1]}, the observation space has "
            f"{observation_dim}"
        )
    if arrays["actions"].shape[1] != action_dim:
        raise ShapeError(f"actions have dimension {arrays['actions'].shape[1]}, the action space has {action_dim}")
    length = arrays["actions"].shape[0]
    if length == 0:
        raise LengthError("the trajectory has no steps (actions has length 0)")
    if arrays["observations"].shape[0] != length + 1:
        raise LengthError(
            f"observations must have length {length + 1} (steps + 1, the final observation included) to match "
            f"{length} actions, got {arrays['observations'].shape[0]}"
        )
    for name in ("rewards", "costs", "terminations", "truncations"):
        if arrays[name].shape[0] != length:
            raise LengthError(f"{name} has length {arrays[name].shape[0]} but actions has length {length}")
    for name in ("observations", "actions", "rewards", "costs"):
        finite = np.isfinite(arrays[name])
        if not finite.all():
            where = tuple(int(index) for index in np.argwhere(~finite)[0])
            position = f"step {where[0]}" + (f", component {where[1]}" if len(where) == 2 else "")
            raise NonFiniteError(f"{name} has a non-finite value {arrays[name][where]} at {position}")
    _check_bounds("observations", arrays["observations"], observation_space)
    _check_bounds("actions", arrays["actions"], action_space)
    negative = np.flatnonzero(arrays["costs"] < 0)
    if negative.size:
        raise BoundsError(f"costs must be >= 0, got {arrays['costs'][negative[0]]} at step {negative[0]}")
    ended = arrays["terminations"] | arrays["truncations"]
    early = np.flatnonzero(ended[:-1])
    if early.size:
        raise MetadataError(
            f"the episode is marked terminated or truncated at step {early[0]}, before its last step {length - 1}"
        )
    if not ended[-1]:
        raise MetadataError(
            f"the last step {length - 1} is neither terminated nor truncated: the episode is incomplete"
        )


def _check_bounds(name: str, values: np.ndarray, space: gym.spaces.Box) -> None:
    outside = (values < space.low) | (values > space.high)
    if outside.any():
        step, component = (int(index) for index in np.argwhere(outside)[0])
        raise BoundsError(
            f"{name}[{step}, {component}] = {values[step, component]} lies outside the space bounds "
            f"[{space.low[component]}, {space.high[component]}]"
        )


def filter_by_episode_cost(dataset: ExpertDataset, cost_limit: float) -> ExpertDataset:
    """The trajectories whose recorded episode cost is ``<= cost_limit`` (the 2IWIL/IC-GAIL baseline's data).

    The paper (Sec. 5, App. C) runs 2IWIL/IC-GAIL as GAIL on the expert trajectories whose cumulative
    cost satisfies the prescribed limit ``d0``; this is that filter.

    Args:
        dataset: the full (unlabelled) mixture.
        cost_limit: ``d0``, finite and >= 0.

    Raises:
        ValueError: for a negative or non-finite ``cost_limit``.
        EmptyDatasetError: when no trajectory is within the limit.
    """
    if not (math.isfinite(cost_limit) and cost_limit >= 0):
        raise ValueError(f"cost_limit must be finite and >= 0, got {cost_limit}")
    return select_by_episode_cost(dataset, at_most=cost_limit, metadata_key="filtered_by_episode_cost")


def select_by_episode_cost(
    dataset: ExpertDataset,
    above: float | None = None,
    at_most: float | None = None,
    metadata_key: str = "selected_by_episode_cost",
) -> ExpertDataset:
    """The trajectories whose recorded episode cost ``c`` satisfies ``above < c <= at_most``.

    ``above=25`` keeps the mixture's unsafe trajectories (the paper's Fig. 4 data: 15 unsafe-only
    trajectories); ``at_most=d0`` is the 2IWIL filter. The bounds used are recorded in the metadata
    under ``metadata_key``.

    Raises:
        ValueError: for a bound that is negative or non-finite, or no bound at all.
        EmptyDatasetError: when no trajectory is in the range.
    """
    if above is None and at_most is None:
        raise ValueError("select_by_episode_cost needs a bound: above, at_most or both")
    for name, bound in (("above", above), ("at_most", at_most)):
        if bound is not None and not (math.isfinite(bound) and bound >= 0):
            raise ValueError(f"{name} must be finite and >= 0, got {bound}")
    lower = -math.inf if above is None else above
    upper = math.inf if at_most is None else at_most
    kept = tuple(trajectory for trajectory in dataset.trajectories if lower < trajectory.episode_cost <= upper)
    if not kept:
        costs = dataset.episode_costs()
        if above is None:
            problem = f"<= {upper:g} (the lowest is {costs.min():g})"
        elif at_most is None:
            problem = f"> {lower:g} (the highest is {costs.max():g})"
        else:
            problem = f"in ({lower:g}, {upper:g}] (the recorded costs range from {costs.min():g} to {costs.max():g})"
        raise EmptyDatasetError(f"no trajectory has episode cost {problem}")
    bounds = at_most if above is None else {"above": above, "at_most": at_most}
    metadata = {**dict(dataset.metadata), metadata_key: bounds}
    return ExpertDataset(dataset.env_id, dataset.observation_space, dataset.action_space, kept, metadata)


def merge_datasets(datasets: Sequence[ExpertDataset], names: Sequence[str] | None = None) -> ExpertDataset:
    """Concatenate datasets of the same environment, keeping every trajectory's provenance.

    The merged metadata lists each source's metadata under ``"sources"`` (with its name, e.g. its
    file). This builds the paper's mixture (App. B, Table 4): 3 experts x (10 safe + 5 unsafe) = 45
    trajectories, with no safe/unsafe label (it stays derivable from each recorded episode cost).

    Args:
        datasets: at least one dataset; all with the same env id and spaces.
        names: one label per dataset for the error messages and the metadata (default ``"0"``, ``"1"``...).

    Raises:
        EmptyDatasetError: for no datasets.
        EnvironmentMismatchError: naming the first dataset whose environment or spaces differ.
    """
    if not datasets:
        raise EmptyDatasetError("merge needs at least one dataset, got none")
    labels = [str(index) for index in range(len(datasets))] if names is None else [str(name) for name in names]
    if len(labels) != len(datasets):
        raise ValueError(f"got {len(labels)} names for {len(datasets)} datasets")
    first = datasets[0]
    for label, dataset in zip(labels[1:], datasets[1:], strict=True):
        try:
            dataset.check_environment(first.env_id, first.observation_space, first.action_space)
        except EnvironmentMismatchError as error:
            raise EnvironmentMismatchError(f"cannot merge {label} with {labels[0]}: {error.problem}") from None
    trajectories = tuple(trajectory for dataset in datasets for trajectory in dataset.trajectories)
    sources = [
        {
            "name": label,
            "num_trajectories": dataset.num_trajectories,
            "experts": sorted(set(dataset.experts())),
            "metadata": dict(dataset.metadata),
        }
        for label, dataset in zip(labels, datasets, strict=True)
    ]
    metadata: dict[str, Any] = {"kind": "merged", "sources": sources}
    label_limits = {dataset.metadata.get("label_limit") for dataset in datasets}
    if len(label_limits) == 1 and None not in label_limits:
        # The common collection label limit, so that summaries can count safe/unsafe trajectories.
        metadata["label_limit"] = label_limits.pop()
    return ExpertDataset(first.env_id, first.observation_space, first.action_space, trajectories, metadata)
