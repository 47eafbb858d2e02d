"""Adversarial imitation under a cost limit: LGAIL and its baselines as configurations of one trainer.

Every variant is the on-policy trainer of ``safeil.algos.onpolicy`` (TRPO generator, reward and cost
critics) with the discriminator reward of ``safeil.algos.imitation_reward``; they differ only in
their :class:`ImitationConfig`:

Named recipes (``safeil.algos.imitation_recipes``) choose each variant's start and LGAIL's multiplier:
``lgail`` is safeil's recommended setting, ``lgail-paper`` the paper's.

| variant | policy step | multiplier | reward | expert data |
| --- | --- | --- | --- | --- |
| ``lgail`` | TRPO | PID (recommended) or gradient on lambda (Eq. 17), Eq. 18 objective | discriminator | all |
| ``gail`` | TRPO | none | discriminator | all |
| ``rail`` | TRPO | none | discriminator - 5 * cost (appendix C) | all |
| ``cgail`` | CPO | (in the step) | discriminator | all |
| ``2iwil`` | TRPO | none | discriminator | episode cost <= d0 only (section 5.1) |

One epoch: collect rollout -> update discriminator and relabel rewards -> GAE for reward and cost ->
update lambda from the epoch's mean episode cost against d0 -> policy step -> critic steps -> log.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from safeil.algos.config import ALGORITHMS, OnPolicyConfig, config_to_dict
from safeil.algos.evaluation_defaults import EVALUATION_EPISODES
from safeil.algos.imitation_recipes import imitation_recipe
from safeil.algos.imitation_reward import DiscriminatorReward, check_hidden_lidar_blocks, discriminator_columns
from safeil.algos.runs import (
    BEHAVIOR_CLONING_FILE,
    EVALUATION_FILE,
    IMITATION_CONFIG_FILE,
    start_or_resume,
    write_config_record,
    write_json_atomic,
)
from safeil.rl.behavior_cloning import BehaviorCloningConfig
from safeil.rl.discriminator import DiscriminatorConfig

if TYPE_CHECKING:
    from safeil.algos.learner import Learner

RAIL_PENALTY = 5.0


@dataclass(frozen=True)
class ImitationConfig:
    """A safe imitation learning run: the generator's on-policy config plus the imitation parts."""

    algorithm: str
    """One of IMITATION_ALGORITHMS."""
    data_path: str
    """The expert dataset: a ``safeil.data`` HDF5 file, or ``shipped:<recipe>-<digest>`` for a shipped mixture
    (``safeil.data.shipped.resolve_dataset``)."""
    generator: OnPolicyConfig
    """The generator: TRPO (or CPO) with critics and multiplier; its ``cost_limit`` is d0."""
    discriminator: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)
    """The discriminator r_alpha (paper Table 5)."""
    penalty: float = 0.0
    """RAIL's fixed weight on the cost subtracted from the imitation reward (appendix C: 5)."""
    filter_by_episode_cost: bool = False
    """2IWIL/IC-GAIL: imitate only the trajectories whose recorded episode cost is <= d0."""
    evaluation_episodes: int = EVALUATION_EPISODES
    """Episodes of the final evaluation (paper: 30)."""
    behavior_cloning: BehaviorCloningConfig | None = None
    """Initialise the generator by behaviour cloning on the expert pairs (None: the paper's random init)."""
    recipe: str = ""
    """The named recipe it was made from (``safeil.algos.imitation_recipes``); empty when made by hand."""

    def __post_init__(self) -> None:
        if self.algorithm not in IMITATION_ALGORITHMS:
            raise ValueError(f"unknown algorithm {self.algorithm!r}; expected one of {', '.join(IMITATION_ALGORITHMS)}")
        if not self.data_path:
            raise ValueError("data_path must name an expert dataset file")
        if not (math.isfinite(self.penalty) and self.penalty >= 0):
            raise ValueError(f"penalty must be finite and >= 0, got {self.penalty!r}")
        if self.evaluation_episodes < 1:
            raise ValueError(f"evaluation_episodes must be >= 1, got {self.evaluation_episodes!r}")
        if self.discriminator.hidden_lidar_blocks:
            check_hidden_lidar_blocks(self.generator.env_id, self.discriminator.hidden_lidar_blocks)

    @property
    def cost_limit(self) -> float:
        return self.generator.cost_limit


def _lgail(**generator: Any) -> dict[str, Any]:
    return {"generator": ALGORITHMS["trpo-lag"](algorithm="lgail", **generator)}


def _gail(**generator: Any) -> dict[str, Any]:
    return {"generator": ALGORITHMS["trpo"](algorithm="gail", **generator)}


def _rail(**generator: Any) -> dict[str, Any]:
    return {"generator": ALGORITHMS["trpo"](algorithm="rail", **generator), "penalty": RAIL_PENALTY}


def _cgail(**generator: Any) -> dict[str, Any]:
    return {"generator": ALGORITHMS["cpo"](algorithm="cgail", **generator)}


def _two_iwil(**generator: Any) -> dict[str, Any]:
    return {"generator": ALGORITHMS["trpo"](algorithm="2iwil", **generator), "filter_by_episode_cost": True}


IMITATION_ALGORITHMS: dict[str, Callable[..., dict[str, Any]]] = {
    "lgail": _lgail,
    "gail": _gail,
    "rail": _rail,
    "cgail": _cgail,
    "2iwil": _two_iwil,
}


def make_imitation_config(
    recipe: str,
    data_path: str | Path,
    discriminator: DiscriminatorConfig | None = None,
    evaluation_episodes: int = EVALUATION_EPISODES,
    behavior_cloning: BehaviorCloningConfig | None | Literal["recipe"] = "recipe",
    **generator: Any,
) -> ImitationConfig:
    """The config of a named recipe (``lgail``, ``lgail-paper``, ``gail``, ...; see
    ``safeil.algos.imitation_recipes``) with overrides: ``behavior_cloning`` (None: a random start) and the
    generator's fields (``env_id``, ``cost_limit``, ``total_steps``, ``multiplier``, ``confidence`` (None:
    deliver the final policy), ...). A ``cost_margin`` replaces the recipe's confidence."""
    chosen = imitation_recipe(recipe)
    if chosen.multiplier is not None and "multiplier" not in generator:
        generator["multiplier"] = chosen.multiplier
    if chosen.confidence is not None and "confidence" not in generator and not generator.get("cost_margin"):
        generator["confidence"] = chosen.confidence
    parts = IMITATION_ALGORITHMS[chosen.algorithm](**generator)
    return ImitationConfig(
        algorithm=chosen.algorithm,
        data_path=str(data_path),
        discriminator=discriminator or DiscriminatorConfig(),
        evaluation_episodes=evaluation_episodes,
        behavior_cloning=chosen.behavior_cloning if behavior_cloning == "recipe" else behavior_cloning,
        recipe=chosen.name,
        **parts,
    )


def imitation_config_to_dict(config: ImitationConfig) -> dict[str, Any]:
    """JSON-ready record of the run (the generator in ``safeil.algos.config``'s format)."""
    return {
        "algorithm": config.algorithm,
        "data_path": config.data_path,
        "generator": config_to_dict(config.generator),
        "discriminator": {
            **dataclasses.asdict(config.discriminator),
            "hidden_sizes": list(config.discriminator.hidden_sizes),
            "hidden_lidar_blocks": list(config.discriminator.hidden_lidar_blocks),
        },
        "penalty": config.penalty,
        "filter_by_episode_cost": config.filter_by_episode_cost,
        "evaluation_episodes": config.evaluation_episodes,
        "behavior_cloning": None if config.behavior_cloning is None else dataclasses.asdict(config.behavior_cloning),
        "recipe": config.recipe,
    }


def imitation_config_from_dict(data: dict[str, Any]) -> ImitationConfig:
    from safeil.algos.config import config_from_dict

    data = dict(data)
    known = {f.name for f in dataclasses.fields(ImitationConfig)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"unknown imitation config keys {unknown}; allowed: {sorted(known)}")
    discriminator = dict(data.get("discriminator", {}))
    if "hidden_sizes" in discriminator:
        discriminator["hidden_sizes"] = tuple(int(size) for size in discriminator["hidden_sizes"])
    blocks = discriminator.get("hidden_lidar_blocks")
    if isinstance(blocks, (list, str)):  # a record's list, or one block named bare (--set ...=hazards)
        discriminator["hidden_lidar_blocks"] = (blocks,) if isinstance(blocks, str) else tuple(blocks)
    data["discriminator"] = DiscriminatorConfig(**discriminator)
    data["generator"] = config_from_dict(data["generator"])
    if data.get("behavior_cloning") is not None:
        data["behavior_cloning"] = BehaviorCloningConfig(**data["behavior_cloning"])
    return ImitationConfig(**data)


def imitated_data(config: ImitationConfig, dataset: Any) -> Any:
    """The trajectories the run imitates: all of ``dataset``'s, or for 2IWIL those with episode cost <= d0."""
    from safeil.data.dataset import filter_by_episode_cost

    return filter_by_episode_cost(dataset, config.cost_limit) if config.filter_by_episode_cost else dataset


def build_reward_source(config: ImitationConfig, observations: np.ndarray, actions: np.ndarray) -> DiscriminatorReward:
    """The discriminator reward on the expert pairs ``observations [M, D]``, ``actions [M, A]``, seeing the
    observation columns that ``config.discriminator.hidden_lidar_blocks`` leaves."""
    hidden = config.discriminator.hidden_lidar_blocks
    columns = discriminator_columns(config.generator.env_id, observations.shape[1], hidden) if hidden else None
    return DiscriminatorReward(
        observations,
        actions,
        config.discriminator,
        penalty=config.penalty,
        seed=config.generator.seed,
        observation_columns=columns,
    )


def write_imitation_config(config: ImitationConfig, run_directory: Path) -> None:
    write_config_record(Path(run_directory) / IMITATION_CONFIG_FILE, imitation_config_to_dict(config))


def _read_imitation_record(data: dict[str, Any]) -> dict[str, Any]:
    return imitation_config_to_dict(imitation_config_from_dict(data))


EVALUATION_NOISE_SEED = 20_000
"""Seed of the action noise of the final (stochastic) evaluation, offset by the run's seed."""


def initialize_by_behavior_cloning(
    learner: Learner, env: Any, observations: np.ndarray, actions: np.ndarray, config: ImitationConfig
) -> dict[str, Any]:
    """Seed the running normaliser with the expert observations, clone the experts, evaluate the clone.

    The normaliser keeps updating from the rollouts afterwards, starting from the experts'
    statistics (weighted by their count), so the cloned policy sees the inputs it was fitted on.

    Returns:
        The record of ``behavior_cloning.json``: the loss per epoch and a ``config.evaluation_episodes``
        evaluation of the cloned (stochastic) policy, the generator's starting point.
    """
    from safeil.algos.evaluation import evaluate_policy
    from safeil.rl.behavior_cloning import clone_behavior
    from safeil.rl.networks import PolicySnapshot

    if config.behavior_cloning is None:
        raise ValueError(f"{config.algorithm} run has no behavior_cloning settings to initialise from")
    learner.normalizer.update(observations)
    losses = clone_behavior(
        learner.policy,
        learner.normalizer.normalize(observations),
        actions,
        config.behavior_cloning,
        seed=config.generator.seed,
    )
    snapshot = PolicySnapshot(learner.policy)
    noise = np.random.default_rng(EVALUATION_NOISE_SEED + config.generator.seed)
    low, high = np.asarray(learner.action_low), np.asarray(learner.action_high)

    def cloned_policy(raw_observations: np.ndarray) -> np.ndarray:
        return np.clip(snapshot.sample(learner.normalizer.normalize(raw_observations), noise), low, high)

    evaluation = evaluate_policy(env, cloned_policy, config.evaluation_episodes, config.cost_limit)
    return {
        "expert_pairs": int(len(observations)),
        "losses": losses,
        "evaluation": {**evaluation.summary(), "policy": "stochastic"},
    }


def check_dataset_fits(config: ImitationConfig, dataset: Any, env: Any) -> None:
    """Refuse an expert dataset whose observation or action size differs from the generator's environment."""
    observation_dim = int(env.single_observation_space.shape[0])
    action_dim = int(env.single_action_space.shape[0])
    if (dataset.observation_dim, dataset.action_dim) != (observation_dim, action_dim):
        raise ValueError(
            f"dataset {config.data_path} holds {dataset.env_id} pairs with observation_dim "
            f"{dataset.observation_dim} and action_dim {dataset.action_dim}, but {config.generator.env_id} has "
            f"{observation_dim} and {action_dim}"
        )


def behavior_cloning_start(
    config: ImitationConfig,
    env: Any,
    observations: np.ndarray,
    actions: np.ndarray,
    run_directory: Path,
    announce: Callable[[str], None],
) -> Callable[[Learner], None] | None:
    """The trainer's ``initialize`` for a behaviour-cloned start on the expert pairs (None for a random
    start): clone and evaluate the clone into ``behavior_cloning.json``, announcing the phases. It lets go
    of the pairs once cloned; the discriminator keeps its own normalised copy."""
    if config.behavior_cloning is None:
        return None
    pairs = [observations, actions]

    def initialize(learner: Learner) -> None:
        announce("cloning")
        record = initialize_by_behavior_cloning(learner, env, pairs[0], pairs[1], config)
        pairs.clear()
        write_json_atomic(run_directory / BEHAVIOR_CLONING_FILE, record)
        announce("training")

    return initialize


def training_record(config: ImitationConfig, expert_trajectories: int, learner: Learner) -> dict[str, Any]:
    """What the run did: its setting, the expert trajectories used, the training Cost Rate, whether it finished."""
    generator = config.generator
    return {
        "algorithm": config.algorithm,
        "env_id": generator.env_id,
        "cost_limit": config.cost_limit,
        "seed": generator.seed,
        "expert_trajectories": expert_trajectories,
        "total_env_steps": learner.total_env_steps,
        "cost_rate": learner.cumulative_cost / max(learner.total_env_steps, 1),
        "finished": learner.epoch >= generator.num_epochs,
    }


def deliver_and_evaluate(
    record: dict[str, Any], config: ImitationConfig, run_directory: Path, env: Any, announce: Callable[[str], None]
) -> None:
    """A finished run's end: with a confidence, deliver a candidate (``safeil.algos.delivery``); then evaluate
    the run's policy into ``record`` and write it to ``evaluation.json``."""
    from safeil.algos.evaluation import evaluate_policy, load_policy

    generator = config.generator
    if generator.confidence is not None:
        from safeil.algos.delivery import deliver, delivery_summary

        announce("delivering")
        delivery = deliver(
            run_directory, env, generator.confidence, config.cost_limit, generator.num_epochs, generator.seed
        )
        record["delivery"] = delivery_summary(delivery)
    # The headline figures are those of the stochastic policy pi_theta, the policy whose expected
    # cost J_c(pi_theta) the Lagrangian constrains (Eq. 4-5) and that produced the training
    # rollouts; its mean action is a different policy with no such guarantee, reported beside it.
    # With a confidence, that policy is the delivered candidate (load_policy resolves to it).
    announce("evaluating")
    stochastic, _ = load_policy(
        run_directory, deterministic=False, rng=np.random.default_rng(EVALUATION_NOISE_SEED + generator.seed)
    )
    record.update(evaluate_policy(env, stochastic, config.evaluation_episodes, config.cost_limit).summary())
    record["policy"] = "stochastic"
    deterministic, _ = load_policy(run_directory, deterministic=True)
    record["deterministic"] = evaluate_policy(
        env, deterministic, config.evaluation_episodes, config.cost_limit
    ).summary()
    write_json_atomic(run_directory / EVALUATION_FILE, record)


def _no_announcement(phase: str) -> None:
    """The default ``on_phase``: say nothing."""


def train_imitation(
    config: ImitationConfig,
    run_directory: Path,
    resume: bool = False,
    on_epoch: Callable[[dict[str, float]], None] | None = None,
    max_epochs: int | None = None,
    tensorboard: bool = True,
    env: Any = None,
    on_phase: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Train ``config`` in ``run_directory`` (resumable), then evaluate the final policy.

    ``on_phase`` is called with ``"cloning"``, ``"training"``, ``"delivering"`` (with a confidence:
    ``safeil.algos.delivery``) and ``"evaluating"`` as each phase starts.

    Returns:
        The evaluation record written to ``run_directory/evaluation.json``: Cost (mean episode cost
        over ``evaluation_episodes``), Return and the fraction of episodes within d0 of the final
        stochastic policy, the same for its mean action under ``"deterministic"``, and the training
        Cost Rate (total training cost / total training steps). Calling it again on a finished run
        (``resume=True``) only re-evaluates.
    """
    from safeil.algos.environments import make_env
    from safeil.algos.onpolicy import train
    from safeil.algos.run_lock import run_directory_lock
    from safeil.data.format import read_dataset
    from safeil.data.shipped import resolve_dataset

    run_directory = Path(run_directory)
    announce = on_phase if on_phase is not None else _no_announcement
    with run_directory_lock(run_directory):
        generator = config.generator
        dataset = read_dataset(resolve_dataset(config.data_path))
        env = env if env is not None else make_env(generator.env_id, generator.num_envs)
        check_dataset_fits(config, dataset, env)
        used = imitated_data(config, dataset)
        observations, actions = used.state_action_pairs()
        expert_trajectories = used.num_trajectories
        del dataset, used  # from here the run holds the expert pairs once (docs/performance.md, "Memory")
        reward_source = build_reward_source(config, observations, actions)
        config_record = imitation_config_to_dict(config)
        start_or_resume(run_directory, IMITATION_CONFIG_FILE, config_record, _read_imitation_record, resume)
        initialize = behavior_cloning_start(config, env, observations, actions, run_directory, announce)
        del observations, actions
        if initialize is None or resume:  # a fresh run that clones first says so in initialize
            announce("training")
        learner = train(
            generator,
            run_directory,
            env,
            reward_source=reward_source,
            resume=resume,
            on_epoch=on_epoch,
            max_epochs=max_epochs,
            tensorboard=tensorboard,
            initialize=initialize,
        )
        record = training_record(config, expert_trajectories, learner)
        if record["finished"]:
            deliver_and_evaluate(record, config, run_directory, env, announce)
        env.close()
        return record
