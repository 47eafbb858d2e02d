"""Building the batched environment for an environment id: the one place where ids are resolved."""

from __future__ import annotations

from typing import Any

from safeil.envs.protocol import SafeVectorEnv

TOY_IDS = ("toy", "ToyGoal-v0")


def make_env(env_id: str, num_envs: int, **kwargs: Any) -> SafeVectorEnv:
    """A :class:`SafeVectorEnv` of ``num_envs`` sub-environments for ``env_id``.

    ``"toy"`` / ``"ToyGoal-v0"`` is the test task of ``safeil.envs.toy``; every other id (the Safety
    Gym tasks, e.g. ``"PointGoal1-v0"``) goes to ``safeil.envs.make_vector``.
    """
    if env_id in TOY_IDS:
        from safeil.envs.toy import ToyGoalVectorEnv

        return ToyGoalVectorEnv(num_envs, **kwargs)
    try:
        from safeil.envs import make_vector  # type: ignore[attr-defined]
    except ImportError as error:
        raise ValueError(
            f"cannot build environment {env_id!r}: the Safety Gym suite (safeil.envs.make_vector) is not "
            f"available ({error}); use --env toy for the test task"
        ) from error
    env: SafeVectorEnv = make_vector(env_id, num_envs, **kwargs)
    return env
