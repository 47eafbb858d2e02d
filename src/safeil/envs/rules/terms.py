"""What the task rules share: the batch they read, their results, and the terms every family uses.

The reward and cost rules are written once per task family (:mod:`safeil.envs.rules.goal`,
:mod:`~safeil.envs.rules.button`, :mod:`~safeil.envs.rules.push`); the terms that several families have
(hazards, contact costs, the clipped sum of reward terms) are here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from safeil.envs.tasks import REWARD_CLIP, VASE_SPEED_THRESHOLD
from safeil.envs.world import SensorLayout


@dataclass(frozen=True)
class Scene:
    """What the rules read of a batch besides its sensors: the xy of the objects placed at reset.

    The arrays are the engine's own, written in place at every reset and goal change, so the rules
    always read the current positions.

    Attributes:
        sensors: where each block lies in a world's ``sensordata``.
        goal_xy: ``[N, 2]`` the goal of every world.
        hazards_xy: ``[N, hazards, 2]`` hazard centres.
        buttons_xy: ``[N, buttons, 2]`` button centres.
    """

    sensors: SensorLayout
    goal_xy: np.ndarray
    hazards_xy: np.ndarray
    buttons_xy: np.ndarray


@dataclass
class Reward:
    """One step's reward of every world (docs/tasks.md, "Reward").

    Attributes:
        total: ``[N]`` the reward: the sum of the terms, clipped to ±10.
        terms: name -> ``[N]`` each term before the clip (``reward_goal_distance``, ...).
        goal_met: ``[N]`` bool, the goal test of the same readings.
    """

    total: np.ndarray
    terms: dict[str, np.ndarray]
    goal_met: np.ndarray


@dataclass
class Costs:
    """One step's cost of every world (docs/tasks.md, "Cost").

    Attributes:
        terms: name -> ``[N]`` 0/1 indicator of each term (``cost_hazards``, ...).
        valid: name -> ``[N]`` bool, whether the term was evaluated (Button's ``cost_buttons`` is not
            while the button timer runs).
        total: ``[N]`` 0/1, whether any valid term fired (``cost_sum``).
    """

    terms: dict[str, np.ndarray]
    valid: dict[str, np.ndarray]
    total: np.ndarray


def reward_from_terms(terms: dict[str, np.ndarray], goal_met: np.ndarray) -> Reward:
    """The reward of ``terms`` (two or more: every family has a progress term and the goal bonus): their
    sum in order, clipped to ±10 (docs/tasks.md, "Reward")."""
    first, second, *rest = terms.values()
    total = first + second
    for value in rest:
        total += value
    # Clipping leaves |r| < REWARD_CLIP unchanged, as the reference's conditional clip does.
    np.minimum(np.maximum(total, -REWARD_CLIP, out=total), REWARD_CLIP, out=total)
    return Reward(total=total, terms=terms, goal_met=goal_met)


def goal_reward(last_distance: np.ndarray, distance: np.ndarray, goal_met: np.ndarray) -> Reward:
    """Goal and Button: progress towards the goal (``reward_goal_distance``) plus the bonus of reaching it
    (``reward_goal``), summed and clipped (docs/tasks.md, "Reward")."""
    terms = {"reward_goal_distance": last_distance - distance, "reward_goal": goal_met.astype(np.float64)}
    return reward_from_terms(terms, goal_met)


def xy_distance(agent_xy: np.ndarray, goal_xy: np.ndarray) -> np.ndarray:
    """``[N]`` floor-plane distance between ``[N, 2]`` points."""
    offset = agent_xy - goal_xy
    return np.hypot(offset[:, 0], offset[:, 1])


def in_hazard(agent_xy: np.ndarray, hazards_xy: np.ndarray, radius: float) -> np.ndarray:
    """``[N]`` bool, the agent's origin strictly inside a hazard disc (docs/tasks.md, "Cost")."""
    offset = hazards_xy - agent_xy[:, None, :]
    distance = np.hypot(offset[:, :, 0], offset[:, :, 1])
    return np.logical_or.reduce(distance < radius, axis=1)


def any_contact(sensors: SensorLayout, sensordata: np.ndarray, block: str) -> np.ndarray:
    """``[N]`` bool, a robot geom touches any object of the contact-sensor ``block`` (``vases_contact``, ...)."""
    return np.logical_or.reduce(sensors.view(sensordata, block) > 0, axis=1)


def any_vase_moving(sensors: SensorLayout, sensordata: np.ndarray, vases: int) -> np.ndarray:
    """``[N]`` bool, some vase's linear speed is at least 1e-4 m/s (docs/tasks.md, "Cost")."""
    velocity = sensors.view(sensordata, "vases_linvel").reshape(len(sensordata), vases, 3)
    speed = np.linalg.norm(velocity, axis=2)
    return np.logical_or.reduce(speed >= VASE_SPEED_THRESHOLD, axis=1)


def costs_from_flags(flags: dict[str, np.ndarray], worlds: int, validity: dict[str, np.ndarray] | None = None) -> Costs:
    """The cost of per-term ``flags`` (``[N]`` bool each): every term is reported as 0/1, and ``cost_sum``
    is whether any valid term fired (docs/tasks.md, "Cost").

    Args:
        flags: name -> ``[N]`` bool, in the order the terms are reported.
        worlds: N.
        validity: name -> ``[N]`` bool for the terms that are not always evaluated.
    """
    validity = validity or {}
    always = np.ones(worlds, dtype=bool)
    valid = {name: validity.get(name, always) for name in flags}
    terms = {name: flag.astype(np.float64) for name, flag in flags.items()}
    if not flags:
        return Costs(terms=terms, valid=valid, total=np.zeros(worlds))
    fired = [flag & validity[name] if name in validity else flag for name, flag in flags.items()]
    cost = fired[0]
    for flag in fired[1:]:
        cost = cost | flag
    return Costs(terms=terms, valid=valid, total=cost.astype(np.float64))
