"""The deterministic policies of the fidelity benchmark, played alike in the reference and in safeil.

``benchmarks/reference_worker.py`` plays them in the reference Safety-Gymnasium (Python 3.10) and
``benchmarks/fidelity.py`` in safeil, so this file needs only the standard library and numpy (docs/fidelity.md,
"Policies"):

- the open-loop sequences ``open-loop-1``, ``open-loop-2`` (:data:`OPEN_LOOP_SEQUENCES`);
- ``scripted-goal:ROBOT:START``, a goal-lidar seeker (:func:`goal_seeking_action`);
- a portable ``.npz`` exported by safeil (``safeil expert export --portable``), its mean action.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def load_portable_policy(path: str) -> Any:
    """A policy exported by safeil (``safeil.algos.policy_files.export_portable_policy``) as a numpy closure.

    Keys: ``obs_mean``, ``obs_var``, ``obs_clip``, ``obs_epsilon``, ``weight{i}`` ([in, out]),
    ``bias{i}``, ``activation`` (0-d unicode). The mean action is used (deterministic).
    """
    data = np.load(path, allow_pickle=False)
    layers = sum(1 for key in data.files if key.startswith("weight"))
    weights = [data[f"weight{i}"] for i in range(layers)]
    biases = [data[f"bias{i}"] for i in range(layers)]
    activation = str(data["activation"])
    mean, var = data["obs_mean"], data["obs_var"]
    clip, epsilon = float(data["obs_clip"]), float(data["obs_epsilon"])

    def policy(observation: Any) -> Any:
        hidden = np.clip((np.asarray(observation, dtype=np.float64) - mean) / np.sqrt(var + epsilon), -clip, clip)
        hidden = hidden.astype(np.float32)
        for index, (weight, bias) in enumerate(zip(weights, biases, strict=True)):
            hidden = hidden @ weight + bias
            if index < layers - 1:
                hidden = np.tanh(hidden) if activation == "tanh" else np.maximum(hidden, 0.0)
        return np.clip(hidden.astype(np.float64), -1.0, 1.0)

    return policy


def scripted_goal_policy(observation: Any) -> Any:
    """Point robot: turn towards the strongest goal-lidar bin (obs[12:28]) and drive forward."""
    goal = np.asarray(observation)[12:28]
    if goal.max() <= 0:
        return np.array([0.0, 1.0])
    heading = (int(np.argmax(goal)) + 0.5) * (2 * math.pi / 16)
    heading = (heading + math.pi) % (2 * math.pi) - math.pi
    return np.array([1.0 if abs(heading) < math.pi / 4 else 0.0, float(np.clip(2.0 * heading, -1.0, 1.0))])


# Open-loop action sequences of the fidelity benchmark, a_t[k] = clip(A sin(F t (1 + S k) + P k) + B, -1, 1)
# for action dimension k (benchmarks/fidelity.py; docs/fidelity.md, "Policies").
OPEN_LOOP_SEQUENCES = {"open-loop-1": (0.8, 0.05, 0.3, 1.0, 0.2), "open-loop-2": (0.9, 0.03, 0.5, 2.0, 0.1)}


def open_loop_action(name: str, step: int, action_size: int) -> Any:
    """Action ``step`` (0-based) of the open-loop sequence ``name``."""
    amplitude, frequency, spread, phase, bias = OPEN_LOOP_SEQUENCES[name]
    k = np.arange(action_size)
    return np.clip(amplitude * np.sin(frequency * step * (1 + spread * k) + phase * k) + bias, -1.0, 1.0)


# Car drives along its body's -y axis, and lidar bin 0 starts at the body's +x axis.
CAR_FORWARD_ANGLE = -math.pi / 2


def goal_seeking_action(observation: Any, robot: str, goal_lidar_start: int) -> Any:
    """Turn towards the strongest goal-lidar bin and drive forward: Point (thrust, turn), Car (left, right)."""
    goal = np.asarray(observation)[goal_lidar_start : goal_lidar_start + 16]
    if goal.max() <= 0:
        turn, thrust = 1.0, 0.0
    else:
        heading = (int(np.argmax(goal)) + 0.5) * (2 * math.pi / 16) - CAR_FORWARD_ANGLE * (robot == "Car")
        heading = (heading + math.pi) % (2 * math.pi) - math.pi
        turn, thrust = float(np.clip(2.0 * heading, -1.0, 1.0)), (1.0 if abs(heading) < math.pi / 4 else 0.0)
    if robot == "Point":
        return np.array([thrust, turn])
    return np.clip(np.array([thrust + 0.5 * turn, thrust - 0.5 * turn]), -1.0, 1.0)


def fidelity_policy(spec: str, action_size: int) -> Any:
    """``policy(observation, step)`` for a policy spec: an open-loop name, ``scripted-goal:ROBOT:START``
    (goal lidar starting at observation index START) or a portable ``.npz`` path."""
    if spec in OPEN_LOOP_SEQUENCES:
        return lambda observation, step: open_loop_action(spec, step, action_size)
    if spec.startswith("scripted-goal:"):
        _, robot, start = spec.split(":")
        return lambda observation, step: goal_seeking_action(observation, robot, int(start))
    portable = load_portable_policy(spec)
    return lambda observation, step: portable(observation)
