"""The Python API: ``safeil.train``, ``safeil.evaluate``, ``safeil.load_policy`` and the recipes.

``train`` runs the same code as ``safeil train`` (a named recipe of ``safeil.algos.imitation_recipes``,
resumable run directory, final evaluation); it also takes your own environment, any Gymnasium
environment that reports a per-step cost in ``info["cost"]`` (through
:class:`safeil.envs.adapters.ExternalVectorEnv`). docs/api.md has a runnable example.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from safeil.algos.evaluation import EvaluationResult, PolicyMetadata
from safeil.algos.evaluation import load_policy as _load_policy
from safeil.algos.evaluation_defaults import EVALUATION_EPISODES, EVALUATION_SEED
from safeil.algos.imitation_recipes import IMITATION_RECIPES, RUN_LENGTHS, ImitationRecipe, recipe_confidence
from safeil.envs.protocol import SafeVectorEnv

TrainingCallback = Callable[[dict[str, float]], None]


def _vector_env(env: str | SafeVectorEnv | Callable[[], Any], num_envs: int) -> tuple[str, SafeVectorEnv]:
    """``(env_id, batched env)`` for an id, a batched env, or a constructor of one Gymnasium env."""
    if isinstance(env, str):
        from safeil.algos.environments import make_env

        return env, make_env(env, num_envs)
    if hasattr(env, "single_observation_space"):
        return str(getattr(env, "env_id", type(env).__name__)), env  # type: ignore[return-value]
    if callable(env):
        from safeil.envs.adapters import ExternalVectorEnv

        vector = ExternalVectorEnv([env] * num_envs)
        spec = getattr(vector.envs[0], "spec", None)
        return str(getattr(spec, "id", None) or type(vector.envs[0]).__name__), vector  # type: ignore[return-value]
    raise ValueError(f"env must be an environment id, a batched safeil env or a constructor, got {env!r}")


def train(
    data: str | Path | None = None,
    env: str | SafeVectorEnv | Callable[[], Any] = "PointGoal1-v0",
    recipe: str = "lgail",
    cost_limit: float | None = None,
    steps: int = RUN_LENGTHS["full"].total_steps,
    out: str | Path = "runs/api",
    seed: int = 0,
    num_envs: int = RUN_LENGTHS["full"].num_envs,
    steps_per_epoch: int = RUN_LENGTHS["full"].steps_per_epoch,
    resume: bool = False,
    on_epoch: TrainingCallback | None = None,
    tensorboard: bool = True,
    **overrides: Any,
) -> dict[str, Any]:
    """Imitate the experts of ``data`` under the cost limit ``cost_limit`` and evaluate the result.

    Args:
        data: an expert dataset (``safeil.data`` HDF5 file; ``safeil data`` builds and imports them); None:
            the shipped mixture of ``env`` (an id with shipped experts), built on first use.
        env: an environment id (``"PointGoal1-v0"``), a batched safeil env, or a constructor of one
            Gymnasium environment that reports its cost in ``info["cost"]`` (``num_envs`` copies are made).
        recipe: a name of :data:`RECIPES` (``lgail`` recommended, ``lgail-paper`` the paper's setting, ...).
        cost_limit: the prescribed d0 on the expected episode cost; None: the paper's for ``env`` (an id of
            its Table 3), as ``safeil train`` does.
        steps: environment steps (a multiple of ``steps_per_epoch``).
        out: the run directory (``config.json``, ``progress.csv``, checkpoints, ``evaluation.json``).
        seed: seed of networks, noise and environments.
        num_envs: parallel environments.
        steps_per_epoch: steps per epoch, all environments together.
        resume: continue the run in ``out`` from its checkpoint.
        on_epoch: called with each epoch's metrics (the row of ``progress.csv``).
        tensorboard: also write TensorBoard scalars.
        **overrides: fields of the generator's :class:`~safeil.algos.config.OnPolicyConfig`
            (``hidden_sizes``, ``multiplier``, ``cost_margin``, ...), or ``behavior_cloning`` /
            ``evaluation_episodes`` of the imitation config. ``confidence=0.9`` (a level, or a
            :class:`~safeil.rl.confidence.ConfidenceConfig`) delivers a policy whose expected cost is
            <= d0 with that confidence (docs/confidence.md); ``confidence=None`` the final policy.

    Returns:
        The final evaluation (``evaluation.json``): Cost, Return, fraction within d0 of the stochastic
        policy (the delivered one, with a confidence, and the delivery's test under ``"delivery"``), the
        same for its mean action under ``"deterministic"``, and the training Cost Rate.
    """
    from safeil.algos.imitation import make_imitation_config, train_imitation

    if isinstance(overrides.get("confidence"), int | float):  # a level: the recipe's confidence at that level
        overrides["confidence"] = recipe_confidence(recipe, level=float(overrides["confidence"]))
    if isinstance(env, str):
        data, cost_limit = _task_defaults(env, data, cost_limit)
    elif data is None or cost_limit is None:
        raise ValueError("train: with your own env, give data (an expert dataset) and cost_limit (d0)")
    env_id, vector = _vector_env(env, num_envs)
    imitation_keys = {
        key: overrides.pop(key) for key in ("behavior_cloning", "evaluation_episodes") if key in overrides
    }
    config = make_imitation_config(
        recipe,
        data,
        env_id=env_id,
        cost_limit=cost_limit,
        total_steps=int(steps),
        num_envs=vector.num_envs,
        steps_per_epoch=steps_per_epoch,
        seed=seed,
        **imitation_keys,
        **overrides,
    )
    try:
        return train_imitation(config, Path(out), resume=resume, on_epoch=on_epoch, tensorboard=tensorboard, env=vector)
    finally:
        vector.close()


def _task_defaults(env_id: str, data: str | Path | None, cost_limit: float | None) -> tuple[str | Path, float]:
    """The shipped mixture and the paper's d0 of a task, where they are not given."""
    from safeil.algos.config import paper_cost_limit
    from safeil.data.shipped import default_dataset, shipped_reference

    short = env_id.removeprefix("safeil/")
    if data is None:
        default_dataset(short)  # built now, on first use, rather than inside the run
        data = shipped_reference(short)
    return data, float(cost_limit) if cost_limit is not None else paper_cost_limit(short)


def load_policy(
    path: str | Path, deterministic: bool = True, seed: int = 0
) -> tuple[Callable[[Any], Any], PolicyMetadata]:
    """``(policy, metadata)`` of a run directory, checkpoint or slim policy file: ``policy(observations
    [N, D]) -> actions [N, A]`` on raw observations (the mean action, or sampled with ``seed``)."""
    import numpy as np

    return _load_policy(path, deterministic=deterministic, rng=np.random.default_rng(seed))


def evaluate(
    policy: str | Path | Callable[[Any], Any],
    env: str | SafeVectorEnv | Callable[[], Any] = "PointGoal1-v0",
    episodes: int = EVALUATION_EPISODES,
    cost_limit: float = 25.0,
    seed: int = EVALUATION_SEED,
    num_envs: int = 10,
    deterministic: bool = True,
) -> EvaluationResult:
    """Episode returns and costs of ``policy`` (a run, checkpoint or policy file, or a function of
    observations), with ``.summary()``: Cost, Return and the fraction of episodes within ``cost_limit``."""
    from safeil.algos.evaluation import evaluate_policy

    if isinstance(policy, str | Path):
        policy = load_policy(policy, deterministic=deterministic, seed=seed)[0]
    _, vector = _vector_env(env, min(num_envs, episodes))
    try:
        return evaluate_policy(vector, policy, episodes, cost_limit, seed=seed)
    finally:
        vector.close()


RECIPES: dict[str, ImitationRecipe] = IMITATION_RECIPES
"""The named recipes ``train`` accepts."""

__all__: Sequence[str] = ("RECIPES", "ImitationRecipe", "evaluate", "load_policy", "train")
