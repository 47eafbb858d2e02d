"""Where the learning reward comes from: a component of the on-policy trainer.

Expert training learns from the environment reward (:class:`EnvironmentReward`). The imitation
learners (GAIL, LGAIL, RAIL, CGAIL) hand the same trainer a discriminator instead: it is shown each
rollout (raw observations and executed actions are in the :class:`~safeil.rl.rollout.Rollout`), may
update itself on it, and relabels the rewards ``[T, N]`` that the GAE and the policy step then use.
The environment reward stays in the rollout for logging; the cost always comes from the environment.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from safeil.rl.rollout import Rollout


class RewardSource(Protocol):
    """Per-step learning rewards for a rollout."""

    def rewards(self, rollout: Rollout, rng: np.random.Generator) -> tuple[np.ndarray, dict[str, float]]:
        """Return the learning rewards ``[T, N]`` for ``rollout`` and scalar metrics to log.

        Called once per epoch, right after the rollout is collected; an adversarial source may
        update itself on the rollout first (``rng`` is the trainer's generator, for its minibatches).
        """
        ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


class EnvironmentReward:
    """The environment's own reward, unchanged (expert training)."""

    def rewards(self, rollout: Rollout, rng: np.random.Generator) -> tuple[np.ndarray, dict[str, float]]:
        del rng
        return rollout.rewards, {}

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        del state
