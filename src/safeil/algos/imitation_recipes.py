"""Named imitation recipes: every algorithm in safeil's recommended setting and in the paper's own.

| recipe | algorithm | generator's start | LGAIL's Lagrange multiplier | delivered policy |
| --- | --- | --- | --- | --- |
| ``lgail`` | LGAIL | BC, 20 epochs | PID Lagrangian at half OmniSafe's gains | tested at 90% confidence (two tests) |
| ``lgail-paper`` | LGAIL | random (Algorithm 1) | gradient on lambda (Eq. 17; Adam, 1, 5e-2, Table 5) | the final one |
| ``gail``, ``rail``, ``cgail``, ``2iwil`` | the baseline | BC, 20 epochs | (none) | the final one |
| ``gail-paper``, ... | the baseline | random | (none) | the final one |

(BC: behaviour cloning on the expert pairs.)

The bare name is what ``safeil train`` and :func:`safeil.algos.imitation.make_imitation_config` give
by default: the setting safeil recommends, which on PointGoal1 reaches d0 = 25 with a higher return in
3e6 steps (docs/results.md). ``-paper`` names the paper's exact setting, so that every comparison with
the paper says which one it ran. Every baseline has both, so the algorithms of a table share a start.

``lgail`` delivers a policy whose expected cost is <= d0 with 90% confidence (``safeil.rl.confidence``,
docs/confidence.md): its multiplier aims under d0 by a safety test's margin, and one of its last policies
is selected and tested on held-out episodes; when that test fails, a second candidate is tested, the two
tests sharing the 10% error budget. The baselines have no multiplier to aim, and the paper's
setting delivers its final policy.

The gains are half of OmniSafe's TRPOPID gains (0.1, 0.01, 0.01). Its K_i is per 20-episode epoch and
LGAIL's epochs hold 10 episodes, so halving K_i keeps lambda's rise per environment step; K_p and K_d
were halved with it (docs/experiments.md).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from safeil.rl.behavior_cloning import BehaviorCloningConfig
from safeil.rl.confidence import ConfidenceConfig
from safeil.rl.multipliers import GradientMultiplierConfig, PIDMultiplierConfig

RECOMMENDED_BC_EPOCHS = 20
"""Behaviour-cloning epochs of the recommended recipes' start."""

LGAIL_PID_GAINS = (0.05, 0.005, 0.005)
"""``(K_p, K_i, K_d)`` of the recommended LGAIL's PID multiplier."""

LGAIL_CONFIDENCE = ConfidenceConfig(level=0.9, fallback_share=0.1)
"""How the recommended LGAIL delivers its policy: at 90%, its first test at 91% and, when that fails, a
second candidate's at 99% (docs/confidence.md; the fallback: docs/experiments.md)."""

PAPER_SUFFIX = "-paper"
BASE_ALGORITHMS = ("lgail", "gail", "rail", "cgail", "2iwil")


@dataclass(frozen=True)
class ImitationRecipe:
    """One named setting of an imitation algorithm.

    Attributes:
        name: e.g. ``lgail`` or ``lgail-paper``.
        algorithm: one of ``BASE_ALGORITHMS``.
        behavior_cloning_epochs: the generator's start (0: a random policy).
        pid_gains: LGAIL's PID gains; None for the gradient multiplier (LGAIL) or no multiplier (the others).
        confidence: how LGAIL delivers its policy; None for the final policy.
    """

    name: str
    algorithm: str
    behavior_cloning_epochs: int
    pid_gains: tuple[float, float, float] | None
    confidence: ConfidenceConfig | None = None

    def __post_init__(self) -> None:
        if self.algorithm not in BASE_ALGORITHMS:
            raise ValueError(f"recipe {self.name!r}: unknown algorithm {self.algorithm!r}")
        if self.behavior_cloning_epochs < 0:
            raise ValueError(f"recipe {self.name!r}: behavior_cloning_epochs must be >= 0")
        if self.pid_gains is not None and self.algorithm != "lgail":
            raise ValueError(f"recipe {self.name!r}: only lgail has a Lagrange multiplier")
        if self.confidence is not None and self.algorithm != "lgail":
            raise ValueError(f"recipe {self.name!r}: only lgail has a multiplier to aim for a confidence")

    @property
    def behavior_cloning(self) -> BehaviorCloningConfig | None:
        return BehaviorCloningConfig(epochs=self.behavior_cloning_epochs) if self.behavior_cloning_epochs else None

    @property
    def multiplier(self) -> PIDMultiplierConfig | GradientMultiplierConfig | None:
        """LGAIL's multiplier component (None for the others, which have none)."""
        if self.algorithm != "lgail":
            return None
        if self.pid_gains is None:
            return GradientMultiplierConfig()
        proportional, integral, derivative = self.pid_gains
        return PIDMultiplierConfig(proportional_gain=proportional, integral_gain=integral, derivative_gain=derivative)


def _recipes() -> dict[str, ImitationRecipe]:
    recipes = {}
    for algorithm in BASE_ALGORITHMS:
        gains = LGAIL_PID_GAINS if algorithm == "lgail" else None
        confidence = LGAIL_CONFIDENCE if algorithm == "lgail" else None
        recipes[algorithm] = ImitationRecipe(algorithm, algorithm, RECOMMENDED_BC_EPOCHS, gains, confidence)
        paper = algorithm + PAPER_SUFFIX
        recipes[paper] = ImitationRecipe(paper, algorithm, 0, None)
    return recipes


IMITATION_RECIPES: dict[str, ImitationRecipe] = _recipes()
"""Every recipe by name."""


def imitation_recipe(name: str) -> ImitationRecipe:
    """The recipe ``name``.

    Raises:
        ValueError: for an unknown name, listing the known ones.
    """
    if name not in IMITATION_RECIPES:
        raise ValueError(f"unknown algorithm {name!r}; expected one of {', '.join(IMITATION_RECIPES)}")
    return IMITATION_RECIPES[name]


def recipe_confidence(name: str, **changes: Any) -> ConfidenceConfig:
    """The confidence of recipe ``name`` with ``changes`` to its fields (``level``, ``aim_margins``, ...): what
    ``--confidence LEVEL`` and its refinements ask for. A recipe that delivers its final policy starts from
    the default :class:`ConfidenceConfig`."""
    return dataclasses.replace(imitation_recipe(name).confidence or ConfidenceConfig(), **changes)


@dataclass(frozen=True)
class RunLength:
    """How long an imitation run is, and how its epochs are made (``num_envs`` episodes of the task's length)."""

    total_steps: int
    num_envs: int
    steps_per_epoch: int


RUN_LENGTHS: dict[str, RunLength] = {
    # The paper's scale: 3e6 steps (its PointGoal1 curves), 10 environments x 1000-step episodes per epoch.
    "full": RunLength(total_steps=3_000_000, num_envs=10, steps_per_epoch=10_000),
    # A few minutes on a laptop: enough to check an installation and watch lambda react, not to converge.
    "demo": RunLength(total_steps=200_000, num_envs=10, steps_per_epoch=10_000),
}
"""``safeil train --preset`` and the defaults of ``safeil.train``."""
