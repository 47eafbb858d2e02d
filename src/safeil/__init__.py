"""safeil: safe imitation learning with a prescribed safety constraint (LGAIL).

Importing ``safeil`` registers the 27 Safety Gym tasks with Gymnasium (``safeil/PointGoal1-v0`` ...).
Without importing it first, ``gymnasium.make("safeil.envs:safeil/PointGoal1-v0")`` does the same.

The Python API (:mod:`safeil.api`, loaded on first use): ``safeil.train``, ``safeil.evaluate``,
``safeil.load_policy`` and ``safeil.RECIPES`` (docs/api.md).
"""

from typing import Any

from safeil._gl_backend import choose_backend

choose_backend()  # before anything imports mujoco, which reads MUJOCO_GL once

import safeil.envs  # noqa: E402, F401  (registers the environments)

__version__ = "0.1.0"

_API = ("train", "evaluate", "load_policy", "RECIPES", "ImitationRecipe")


def __getattr__(name: str) -> Any:
    """The API names, imported from :mod:`safeil.api` when first asked for (it loads torch)."""
    if name in _API:
        import safeil.api

        return getattr(safeil.api, name)
    raise AttributeError(f"module 'safeil' has no attribute {name!r}")
