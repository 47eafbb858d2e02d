"""How many physics threads a batch uses when the caller names none, and that the count never changes a bit."""

from __future__ import annotations

import os

import numpy as np
import pytest

from safeil.envs.physics import default_physics_threads
from safeil.envs.vector import SafetyNavVectorEnv
from safeil.sweep.worker import SINGLE_THREAD_ENVIRONMENT

CORES = len(os.sched_getaffinity(0))


@pytest.mark.parametrize(
    ("omp", "worlds", "expected"),
    [
        (None, 64, CORES),  # every core this process may use
        (None, 1, 1),  # never more threads than worlds
        ("1", 64, 1),
        (" 1 , 3", 64, 1),  # OpenMP's nested form: the first level
        ("0", 64, CORES),  # not a positive integer: ignored, as OpenMP ignores it
        ("many", 64, CORES),
        (str(CORES + 5), 64, CORES),  # a cap, not a request for more than the cores
    ],
)
def test_the_default_is_the_usable_cores_capped_by_omp_num_threads(
    monkeypatch: pytest.MonkeyPatch, omp: str | None, worlds: int, expected: int
) -> None:
    if omp is None:
        monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    else:
        monkeypatch.setenv("OMP_NUM_THREADS", omp)
    assert default_physics_threads(worlds) == expected


def test_a_sweep_job_steps_its_physics_on_one_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    for name, value in SINGLE_THREAD_ENVIRONMENT.items():
        monkeypatch.setenv(name, value)
    env = SafetyNavVectorEnv("Point", "Goal", 1, num_envs=8)
    assert env.engine.physics.num_threads == 1
    env.close()


def _trajectory(threads: int) -> list[np.ndarray]:
    env = SafetyNavVectorEnv("Car", "Button", 1, num_envs=5, num_threads=threads)
    observations, _ = env.reset(seed=7)
    arrays = [observations]
    for action in np.random.default_rng(0).uniform(-1, 1, (60, 5, env.single_action_space.shape[0])):
        observations, rewards, terminated, truncated, info = env.step(action)
        arrays += [observations, rewards, terminated, truncated, info["cost"]]
    env.close()
    return arrays


def test_the_thread_count_changes_no_bit_of_a_trajectory() -> None:
    one, three = _trajectory(1), _trajectory(3)
    assert all(a.tobytes() == b.tobytes() for a, b in zip(one, three, strict=True))
