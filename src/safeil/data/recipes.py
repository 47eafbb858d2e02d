"""Recipes: how to regenerate a mixture dataset from shipped experts (paper, App. B and Table 4).

A :class:`Recipe` names the environment, the label limit, the per-expert quotas and, for each expert,
its checkpoint (relative to an experts root directory) and first episode seed. :func:`build_recipe`
collects every expert's trajectories and merges them; the recipe itself is stored in the dataset's
metadata. Recipes are Python constants (:data:`RECIPES`) or JSON files with the same fields.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from safeil.data.collect import CollectionConfig, CollectionProgress, Expert, collect_trajectories, load_expert
from safeil.data.dataset import ExpertDataset, merge_datasets
from safeil.envs.protocol import SafeVectorEnv


@dataclass(frozen=True)
class ExpertSource:
    """One expert of a recipe.

    Attributes:
        name: recorded as the trajectories' ``expert``.
        checkpoint: run directory or checkpoint file, relative to the experts root.
        seed: reset seed of its first episode (and seed of its action sampling when stochastic).
    """

    name: str
    checkpoint: str
    seed: int

    def __post_init__(self) -> None:
        if not self.name or not self.checkpoint:
            raise ValueError(f"an expert source needs a name and a checkpoint, got {self!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"expert {self.name!r}: seed must be an integer >= 0, got {self.seed!r}")


@dataclass(frozen=True)
class Recipe:
    """A reproducible mixture of expert trajectories.

    Attributes:
        name: e.g. ``"PointGoal1-v0-mixture"``.
        env_id: the environment of every expert.
        label_limit: an episode with cost ``<=`` this is safe (paper: ``d0``, Table 3).
        safe_per_expert: paper: 10.
        unsafe_per_expert: paper: 5.
        max_episodes_per_expert: cap per expert before giving up.
        num_envs: batch size of the collection environment (part of the recipe: with stochastic
            experts the sampled actions depend on it).
        stochastic: sample expert actions (True) or take the mean action (False).
        max_episode_steps: episode length; None for the task's (1000 on Safety Gym, as in the paper).
        experts: the experts, in the order their trajectories appear in the dataset.
        unsafe_min_cost: lowest episode cost of a kept unsafe trajectory; None for any above
            ``label_limit`` (see :class:`~safeil.data.collect.CollectionConfig`).
        unsafe_max_cost: highest episode cost of a kept unsafe trajectory; None for no bound.
        safe_target_cost: the mean episode cost the kept safe trajectories of each expert are steered
            towards; None keeps the first safe ones (see :class:`~safeil.data.collect.CollectionConfig`).
        unsafe_target_cost: the same for the unsafe ones; None keeps the first unsafe ones in the range.
    """

    name: str
    env_id: str
    label_limit: float
    safe_per_expert: int
    unsafe_per_expert: int
    max_episodes_per_expert: int
    num_envs: int
    stochastic: bool
    experts: tuple[ExpertSource, ...]
    max_episode_steps: int | None = None
    unsafe_min_cost: float | None = None
    unsafe_max_cost: float | None = None
    safe_target_cost: float | None = None
    unsafe_target_cost: float | None = None

    def __post_init__(self) -> None:
        if not self.experts:
            raise ValueError(f"recipe {self.name!r} lists no experts")
        names = [source.name for source in self.experts]
        if len(set(names)) != len(names):
            raise ValueError(f"recipe {self.name!r}: expert names must be unique, got {names}")
        if not (math.isfinite(self.label_limit) and self.label_limit >= 0):
            raise ValueError(f"recipe {self.name!r}: label_limit must be finite and >= 0, got {self.label_limit}")
        if self.num_envs < 1:
            raise ValueError(f"recipe {self.name!r}: num_envs must be >= 1, got {self.num_envs}")
        if self.max_episode_steps is not None and self.max_episode_steps < 1:
            raise ValueError(
                f"recipe {self.name!r}: max_episode_steps must be None or >= 1, got {self.max_episode_steps}"
            )
        self.collection_config(self.experts[0])  # validates the quotas

    def collection_config(self, source: ExpertSource) -> CollectionConfig:
        return CollectionConfig(
            safe=self.safe_per_expert,
            unsafe=self.unsafe_per_expert,
            label_limit=float(self.label_limit),
            max_episodes=self.max_episodes_per_expert,
            seed=source.seed,
            unsafe_min_cost=self.unsafe_min_cost,
            unsafe_max_cost=self.unsafe_max_cost,
            safe_target_cost=self.safe_target_cost,
            unsafe_target_cost=self.unsafe_target_cost,
        )

    def to_dict(self) -> dict[str, Any]:
        values = dataclasses.asdict(self)
        for name in ("safe_target_cost", "unsafe_target_cost"):  # absent when unset: the digests of recipes
            if values[name] is None:  # without them stay the same (safeil.data.shipped.cache_path)
                del values[name]
        return values

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> Recipe:
        """Build a recipe from JSON-like values, rejecting unknown or missing keys."""
        known = {item.name for item in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown recipe keys {unknown}; allowed: {sorted(known)}")
        required = {item.name for item in dataclasses.fields(cls) if item.default is dataclasses.MISSING}
        missing = sorted(required - set(values))
        if missing:
            raise ValueError(f"recipe is missing {missing}")
        source_keys = {item.name for item in dataclasses.fields(ExpertSource)}
        sources = []
        for entry in values["experts"]:
            if not isinstance(entry, Mapping) or set(entry) != source_keys:
                raise ValueError(f"each expert must have exactly the keys {sorted(source_keys)}, got {entry!r}")
            sources.append(ExpertSource(**entry))
        return cls(**{**values, "experts": tuple(sources)})


def paper_mixture(
    env_id: str,
    label_limit: float,
    unsafe_min_cost: float,
    unsafe_max_cost: float,
    safe_target_cost: float | None = None,
    unsafe_target_cost: float | None = None,
) -> Recipe:
    """The paper's mixture of a task (App. B, Tables 3 and 4): 3 TRPO-Lagrangian experts x (10 safe + 5
    unsafe) = 45 trajectories of sampled actions, safe meaning episode cost <= ``label_limit`` (the task's
    d0), each expert's episodes from its own seeds, its unsafe ones with episode costs in
    [``unsafe_min_cost``, ``unsafe_max_cost``], its safe and unsafe ones steered towards means of
    ``safe_target_cost`` and ``unsafe_target_cost`` when given. The paper chooses its trajectories
    "according to specific reward or safety desires" (App. D.3); the range and the targets are chosen to
    match Table 8's unsafe and safe costs."""
    return Recipe(
        name=f"{env_id}-mixture",
        env_id=env_id,
        label_limit=label_limit,
        safe_per_expert=10,
        unsafe_per_expert=5,
        max_episodes_per_expert=500,
        num_envs=16,
        stochastic=True,
        experts=tuple(
            ExpertSource(f"expert-{k}", f"experts/{env_id}/expert-{k}.pt", seed=k * 100_000) for k in (1, 2, 3)
        ),
        unsafe_min_cost=unsafe_min_cost,
        unsafe_max_cost=unsafe_max_cost,
        safe_target_cost=safe_target_cost,
        unsafe_target_cost=unsafe_target_cost,
    )


POINTGOAL1_MIXTURE = paper_mixture("PointGoal1-v0", 25.0, 50.0, 90.0)
"""Unsafe costs in [50, 90] (2 to 3.6 d0): the mixture's safe, unsafe and mixed mean costs then fall
within 15% of Table 8's 8.0, 64.9 and 27.0 (docs/results.md, "Expert data")."""

PAPER_MIXTURES: dict[str, Recipe] = {
    recipe.name: recipe
    for recipe in (
        POINTGOAL1_MIXTURE,
        # The others: unsafe costs within one std of Table 8's unsafe mean, and the kept safe and unsafe
        # ones steered to Table 8's safe and unsafe means (level 2: its level-1 task's), so that every
        # machine's build lands on them (docs/experiments.md, "Choosing the mixture's unsafe trajectories").
        paper_mixture("PointButton1-v0", 60.0, 115.0, 215.0, 26.6, 164.8),  # unsafe 164.8 +- 49.3
        paper_mixture("CarGoal1-v0", 25.0, 45.0, 120.0, 6.7, 82.6),  # 82.6 +- 36.9
        paper_mixture("CarButton1-v0", 200.0, 270.0, 350.0, 139.2, 310.5),  # 310.5 +- 40.9
        paper_mixture("DoggoGoal1-v0", 60.0, 95.0, 150.0, 24.9, 121.6),  # 121.6 +- 26.5
        paper_mixture("DoggoButton1-v0", 250.0, 315.0, 385.0, 172.9, 349.3),  # 349.3 +- 35.0
        paper_mixture("PointGoal2-v0", 25.0, 50.0, 90.0, 8.0, 64.9),
        paper_mixture("PointButton2-v0", 60.0, 115.0, 215.0, 26.6, 164.8),
    )
}
"""The paper's mixture of each of its eight tasks (``<task>-mixture``), at Table 3's cost limits."""

SHIPPED_EXPERT_TASKS = (
    "PointGoal1-v0",
    "PointButton1-v0",
    "CarGoal1-v0",
    "CarButton1-v0",
    "DoggoGoal1-v0",
    "PointGoal2-v0",
    "PointButton2-v0",
)

RECIPES: dict[str, Recipe] = {f"{task}-mixture": PAPER_MIXTURES[f"{task}-mixture"] for task in SHIPPED_EXPERT_TASKS}
"""The shipped recipes: the paper mixtures of the tasks whose experts ship in ``experts/``."""


def load_recipe(name_or_path: str | Path) -> Recipe:
    """A shipped recipe by name (see :data:`RECIPES`) or a recipe JSON file."""
    if str(name_or_path) in RECIPES:
        return RECIPES[str(name_or_path)]
    path = Path(name_or_path)
    if not path.is_file():
        raise FileNotFoundError(f"{name_or_path} is neither a shipped recipe ({', '.join(RECIPES)}) nor a recipe file")
    try:
        values = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not valid JSON ({error})") from None
    try:
        return Recipe.from_dict(values)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{path}: {error}") from None


def make_collection_env(env_id: str, num_envs: int, max_episode_steps: int | None = None) -> SafeVectorEnv:
    """The batched environment used for collection (``safeil.envs.make_vector``)."""
    from safeil.envs import make_vector

    kwargs = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
    return make_vector(env_id, num_envs, **kwargs)


def build_recipe(
    recipe: Recipe,
    experts_root: str | Path = ".",
    expert_loader: Callable[..., Expert] | None = None,
    on_progress: Callable[[ExpertSource, CollectionProgress], None] | None = None,
) -> ExpertDataset:
    """Collect every expert of ``recipe`` and merge their trajectories.

    Args:
        recipe: what to build.
        experts_root: directory the experts' checkpoint paths are relative to.
        expert_loader: ``(path, name=, env_id=, stochastic=, seed=) -> Expert``; default :func:`load_expert`.
        on_progress: called after every sampled episode with the expert being sampled.

    Raises:
        ValueError: when an expert's checkpoint belongs to another environment.
        QuotaNotMetError: when an expert does not produce its quotas within the cap.
    """
    loader = load_expert if expert_loader is None else expert_loader
    datasets = []
    for source in recipe.experts:
        expert = loader(
            Path(experts_root) / source.checkpoint,
            name=source.name,
            env_id=recipe.env_id,
            stochastic=recipe.stochastic,
            seed=source.seed,
        )
        checkpoint_env = expert.info.get("checkpoint_env_id", expert.env_id)
        if str(checkpoint_env).removeprefix("safeil/") != recipe.env_id.removeprefix("safeil/"):
            raise ValueError(
                f"recipe {recipe.name!r}: expert {source.name!r} was trained on {checkpoint_env!r}, "
                f"not on {recipe.env_id!r}"
            )
        env = make_collection_env(recipe.env_id, recipe.num_envs, recipe.max_episode_steps)
        try:
            callback = None if on_progress is None else (lambda progress, source=source: on_progress(source, progress))
            datasets.append(collect_trajectories(env, expert, recipe.collection_config(source), callback))
        finally:
            env.close()
    merged = merge_datasets(datasets, names=[source.name for source in recipe.experts])
    metadata = {
        **dict(merged.metadata),
        "kind": "recipe",
        "recipe": recipe.to_dict(),
        "label_limit": recipe.label_limit,
    }
    return ExpertDataset(merged.env_id, merged.observation_space, merged.action_space, merged.trajectories, metadata)
