"""Native batched vector environment of the Safety Gym tasks (Gymnasium ``VectorEnv``).

``gymnasium.make_vec("safeil/PointGoal1-v0", num_envs=32, vectorization_mode="vector_entry_point")``
returns a :class:`SafetyNavVectorEnv`. It also implements safeil's :class:`SafeVectorEnv` protocol
(``reset_batch``/``step_batch``), the allocation-light path the learners use.

Autoreset: "same step" (``gymnasium.vector.AutoresetMode.SAME_STEP``). When sub-environment i ends an
episode, it is reset inside the same ``step`` call: the returned ``obs[i]`` is the first observation of
the next episode, and ``info["final_obs"][i]`` (with mask ``info["_final_obs"]``) is the last
observation of the finished one. Rewards and costs returned by that call belong to the finished
episode's last transition. Unlike Gymnasium's default object arrays, ``info["final_obs"]`` is a float
array of shape ``[N, obs_dim]``; rows of sub-environments that did not finish equal ``obs``.

Info keys of ``step`` (each an array over the batch): ``cost`` (0/1), one ``cost_*`` indicator per
cost term of the task (``cost_buttons`` is 0 and masked out by ``_cost_buttons`` while the button timer
runs), one ``reward_*`` entry per reward term of the task (they sum to the reward unless its ±10 clip
applies; docs/tasks.md, "Reward"), ``goal_met``, ``physics_error`` (MuJoCo became unstable: the episode
was truncated and reset), ``action_clipped`` (number of action components clipped to [-1, 1] in this step).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from safeil.envs.engine import MAX_EPISODE_STEPS, SafetyNavEngine
from safeil.envs.protocol import VectorStep
from safeil.envs.robots import ROBOTS
from safeil.envs.tasks import task_spec


def observation_space(engine: SafetyNavEngine) -> gym.spaces.Box:
    """Sensor entries are unbounded, lidar entries lie in [0, 1] (docs/tasks.md, "Observation")."""
    sensor = engine.robot.observation_size
    low = np.full(engine.observation_size, -np.inf)
    high = np.full(engine.observation_size, np.inf)
    low[sensor:] = 0.0
    high[sensor:] = 1.0
    return gym.spaces.Box(low=low, high=high, dtype=np.float64)


def action_space(engine: SafetyNavEngine) -> gym.spaces.Box:
    return gym.spaces.Box(low=-1.0, high=1.0, shape=(engine.action_size,), dtype=np.float64)


def validate_actions(actions: Any, num_envs: int, action_size: int) -> np.ndarray:
    """Check a batch of actions: shape ``[num_envs, action_size]`` and finite values.

    Raises:
        ValueError: naming the expected shape, a dtype that does not cast safely to float64 (Gymnasium's
            ``Box.contains`` rule: complex, object or string actions), or the first sub-environment
            with a NaN/inf action.
    """
    array = np.asarray(actions)
    if not np.can_cast(array.dtype, np.float64):
        raise ValueError(f"actions must be real numbers (a dtype that casts safely to float64), got {array.dtype}")
    array = array.astype(np.float64, copy=False)
    if array.shape != (num_envs, action_size):
        raise ValueError(f"actions must have shape ({num_envs}, {action_size}), got {array.shape}")
    # One reduction over the whole batch in the common case (a ufunc reduce, without .all()'s wrapper);
    # the per-sub-environment check only to name the culprit.
    if not np.logical_and.reduce(np.isfinite(array), axis=None):
        finite = np.isfinite(array).all(axis=1)
        bad = int(np.flatnonzero(~finite)[0])
        raise ValueError(f"action for sub-environment {bad} is not finite: {array[bad].tolist()}")
    return array


def sub_seeds(seed: int | Sequence[int | None] | None, num_envs: int) -> list[int | None]:
    """Per-sub-environment seeds: an int s gives s, s+1, ...; a sequence is used as given."""
    if seed is None:
        return [None] * num_envs
    if isinstance(seed, int | np.integer):
        return [int(seed) + index for index in range(num_envs)]
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise ValueError(f"expected {num_envs} seeds, got {len(seeds)}")
    return [None if value is None else int(value) for value in seeds]


class SafetyNavVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` worlds of one Safety Gym task, stepped together on the cores it may use.

    Args:
        robot: "Point", "Car" or "Doggo".
        task: "Goal", "Button" or "Push".
        level: 0, 1 or 2.
        num_envs: batch size.
        num_threads: physics threads (default: the cores this process may use, at most ``num_envs``;
            ``safeil.envs.physics.default_physics_threads``).
        max_episode_steps: time limit, 1000 as in the reference.
        render_mode: ``"rgb_array"`` renders sub-environment 0.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": ["rgb_array"]}

    def __init__(
        self,
        robot: str,
        task: str,
        level: int,
        num_envs: int = 1,
        num_threads: int | None = None,
        max_episode_steps: int = MAX_EPISODE_STEPS,
        render_mode: str | None = None,
        **render_kwargs: Any,
    ) -> None:
        if robot not in ROBOTS:
            raise ValueError(f"robot must be one of {sorted(ROBOTS)}, got {robot!r}")
        self.engine = SafetyNavEngine(ROBOTS[robot], task_spec(task, level), num_envs, num_threads, max_episode_steps)
        self.num_envs = num_envs
        self.single_observation_space: gym.spaces.Box = observation_space(self.engine)
        self.single_action_space: gym.spaces.Box = action_space(self.engine)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = render_mode
        self._render_kwargs = render_kwargs
        self._renderer: Any = None
        self.task_name = f"{robot}{task}{level}"
        self._needs_reset = True

    # -------------------------------------------------------- safeil protocol

    def reset_batch(self, seed: int | Sequence[int | None] | None = None) -> np.ndarray:
        for index, value in enumerate(sub_seeds(seed, self.num_envs)):
            if seed is not None:
                self.engine.seed_world(index, value)
        self.engine.reset_worlds(np.arange(self.num_envs))
        self._needs_reset = False
        return self.engine.observations()

    def step_batch(self, actions: np.ndarray) -> VectorStep:
        step, _ = self._step(actions, with_info=False)
        return step

    def _step(self, actions: Any, with_info: bool = True) -> tuple[VectorStep, dict[str, Any]]:
        """One batched step with same-step autoreset; the info dict only ``with_info`` (``step_batch``
        has no use for it, and building it is a measurable part of a step's Python work)."""
        if self._needs_reset:
            raise gym.error.ResetNeeded("call reset() before step(): the worlds hold no episode yet")
        engine = self.engine
        checked = validate_actions(actions, self.num_envs, engine.action_size)
        raw = engine.step(checked)
        done = raw.terminated | raw.truncated
        observations = raw.observations
        final_observations = observations
        if np.logical_or.reduce(done):
            finished = np.flatnonzero(done)
            final_observations = observations.copy()
            engine.reset_worlds(finished)
            observations[finished] = engine.observations(finished)
        info: dict[str, Any] = {}
        if with_info:
            info = {
                "cost": raw.costs,
                "goal_met": raw.goal_met,
                "physics_error": raw.physics_error,
                "action_clipped": raw.clipped_actions,
                "final_obs": final_observations,
                "_final_obs": done,
            }
            info.update(raw.reward_terms)
            for name, term in raw.cost_terms.items():
                info[name] = term * raw.cost_terms_valid[name]
                info[f"_{name}"] = raw.cost_terms_valid[name]
        step = VectorStep(
            observations=observations,
            rewards=raw.rewards,
            costs=raw.costs,
            terminated=raw.terminated,
            truncated=raw.truncated,
            final_observations=final_observations,
        )
        return step, info

    # -------------------------------------------------------- gymnasium API

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            # Seed the batched action space too, as gymnasium's vector envs do.
            self.action_space.seed(seed if isinstance(seed, int) else None)
        return self.reset_batch(seed), {}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        step, info = self._step(actions)
        return step.observations, step.rewards, step.terminated, step.truncated, info

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        if self.render_mode is None:
            return None
        from safeil.envs.render import render_world

        self._renderer = render_world(self.engine, 0, self._renderer, **self._render_kwargs)
        return self._renderer.last_frame

    def close_extras(self, **kwargs: Any) -> None:
        self.engine.close()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def physics_data(self, index: int) -> Any:
        """MuJoCo ``MjData`` of sub-environment ``index`` (inspection and fault-injection tests)."""
        return self.engine.datas[index]
