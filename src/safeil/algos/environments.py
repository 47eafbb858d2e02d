"""Building the batched environment for an environment id (:func:`safeil.envs.make_vector`, which
resolves every id: the Safety Gym tasks and the test task ``"toy"``)."""

from __future__ import annotations

from typing import Any

from safeil.envs import make_vector
from safeil.envs.protocol import SafeVectorEnv


def make_env(env_id: str, num_envs: int, **kwargs: Any) -> SafeVectorEnv:
    """A :class:`SafeVectorEnv` of ``num_envs`` sub-environments for ``env_id``."""
    return make_vector(env_id, num_envs, **kwargs)
