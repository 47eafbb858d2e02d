"""The compiled layout kernels against the pure-Python reference path (spec 4.4, 7.1, 8).

For every task and level and hundreds of seeds, :func:`sample_layout` (numba kernels) and
:func:`sample_layout_python` must give the same positions, yaws and goal button, and leave the generator in
the same state, bit for bit; likewise :func:`resample_goal` and :func:`resample_goal_python`. The reference
layouts of the spec's test vectors are checked in test_envs_reference.py.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("numba")

from safeil.envs import layout  # noqa: E402
from safeil.envs.layout import (  # noqa: E402
    Layout,
    LayoutError,
    resample_goal,
    resample_goal_python,
    sample_layout,
    sample_layout_python,
)
from safeil.envs.tasks import LEVELS, TASK_NAMES, task_spec  # noqa: E402

SEEDS = range(250)
TASK_LEVELS = [(task, level) for task in TASK_NAMES for level in LEVELS]


def assert_same_state(first: np.random.RandomState, second: np.random.RandomState) -> None:
    """Both generators are at the same point of the same stream (key, position and cached Gaussian)."""
    first_state, second_state = first.get_state(), second.get_state()
    assert first_state[0] == second_state[0]
    np.testing.assert_array_equal(first_state[1], second_state[1])
    assert first_state[2:] == second_state[2:]


def assert_same_layout(reference: Layout, kernel: Layout) -> None:
    assert kernel.names == reference.names
    np.testing.assert_array_equal(kernel.positions, reference.positions)
    np.testing.assert_array_equal(kernel.keepouts, reference.keepouts)
    assert kernel.yaws == reference.yaws  # exact float equality, entry by entry
    assert kernel.goal_button == reference.goal_button


def test_kernel_path_is_the_default():
    assert layout.layout_kernel is not None
    assert layout.USE_KERNEL


@pytest.mark.parametrize(("task", "level"), TASK_LEVELS)
def test_kernel_layouts_match_python_path(task, level):
    spec = task_spec(task, level)
    for seed in SEEDS:
        reference_rng, kernel_rng = np.random.RandomState(seed), np.random.RandomState(seed)
        reference = sample_layout_python(reference_rng, spec)
        kernel = sample_layout(kernel_rng, spec)
        assert_same_layout(reference, kernel)
        assert_same_state(reference_rng, kernel_rng)


@pytest.mark.parametrize(("task", "level"), TASK_LEVELS)
def test_kernel_layouts_continue_the_same_stream(task, level):
    """Consecutive layouts from one generator, with the per-step doubles of an episode in between (spec 8)."""
    spec = task_spec(task, level)
    reference_rng, kernel_rng = np.random.RandomState(12345), np.random.RandomState(12345)
    for episode in range(40):
        assert_same_layout(sample_layout_python(reference_rng, spec), sample_layout(kernel_rng, spec))
        assert_same_state(reference_rng, kernel_rng)
        steps = episode * 7
        np.testing.assert_array_equal(reference_rng.random_sample(steps), kernel_rng.random_sample(steps))


def test_kernel_push_layouts_with_car_box_keepout():
    """The Car's push box has keep-out 0.125 instead of 0.2."""
    for level in LEVELS:
        spec = task_spec("Push", level)
        for seed in range(100):
            reference_rng, kernel_rng = np.random.RandomState(seed), np.random.RandomState(seed)
            reference = sample_layout_python(reference_rng, spec, box_keepout=0.125)
            kernel = sample_layout(kernel_rng, spec, box_keepout=0.125)
            assert_same_layout(reference, kernel)
            assert_same_state(reference_rng, kernel_rng)


@pytest.mark.parametrize(("task", "level"), [("Button", 1), ("Button", 2), ("Goal", 2), ("Push", 2)])
def test_kernel_resumes_when_the_doubles_run_out(task, level, monkeypatch):
    """Tiny first blocks make the kernels stop for more doubles in nearly every attempt and goal re-draw."""
    monkeypatch.setitem(layout.INITIAL_DOUBLES, task, (3, 3, 3))
    spec = task_spec(task, level)
    for seed in range(60):
        reference_rng, kernel_rng = np.random.RandomState(seed), np.random.RandomState(seed)
        assert_same_layout(sample_layout_python(reference_rng, spec), sample_layout(kernel_rng, spec))
        assert_same_state(reference_rng, kernel_rng)


@pytest.mark.parametrize(("task", "level"), [("Goal", 1), ("Goal", 2), ("Push", 1), ("Push", 2)])
def test_kernel_goal_redraws_match_python_path(task, level):
    """Goal re-draws of an episode (spec 7.1): after moved objects and a varying number of steps."""
    spec = task_spec(task, level)
    for seed in range(200):
        reference_rng, kernel_rng = np.random.RandomState(seed), np.random.RandomState(seed)
        reference, kernel = sample_layout_python(reference_rng, spec), sample_layout(kernel_rng, spec)
        moved = np.random.RandomState(10_000 + seed)
        for redraw in range(3):
            # The agent (and a vase or the box) moved during the episode; some steps consumed doubles.
            shift = moved.uniform(-0.3, 0.3, size=(2, 2))
            for entry in (reference, kernel):
                entry.positions[0] += shift[0]
                entry.positions[-1] += shift[1]
            steps = seed % 5 + redraw
            np.testing.assert_array_equal(reference_rng.random_sample(steps), kernel_rng.random_sample(steps))
            reference_goal = resample_goal_python(reference_rng, reference, spec.extents, spec.goal_keepout)
            kernel_goal = resample_goal(kernel_rng, kernel, spec.extents, spec.goal_keepout)
            assert (reference_goal is None) == (kernel_goal is None)
            if reference_goal is not None:
                np.testing.assert_array_equal(kernel_goal, reference_goal)
            np.testing.assert_array_equal(kernel.positions, reference.positions)
            assert_same_state(reference_rng, kernel_rng)


def crowded_layout() -> Layout:
    """A 7 x 7 grid of blockers (keep-out 0.1, 0.4 apart) with one gap: a goal of keep-out 0.28 fits only in a
    small pocket at the gap (a few thousand candidates, sometimes more than 10,000), one of 0.5 nowhere."""
    grid = np.linspace(-1.2, 1.2, 7)
    blockers = [(x, y) for x in grid for y in grid if (x, y) != (grid[1], grid[1])]
    names = ["agent", "goal"] + [f"hazard{index}" for index in range(len(blockers) - 1)]
    positions = np.array([blockers[0], (0.0, 0.0)] + blockers[1:])
    keepouts = np.full(len(names), 0.1)
    return Layout(names=names, positions=positions, keepouts=keepouts, yaws={})


@pytest.mark.parametrize("goal_keepout", [0.1, 0.28, 0.5])
def test_kernel_goal_redraw_with_many_or_all_candidates_rejected(goal_keepout):
    """Long goal re-draws across many extensions, and the 10,000-candidate failure (``None``)."""
    outcomes = set()
    for seed in range(20):
        reference_rng, kernel_rng = np.random.RandomState(seed), np.random.RandomState(seed)
        reference, kernel = crowded_layout(), crowded_layout()
        reference_goal = resample_goal_python(reference_rng, reference, 1.5, goal_keepout)
        kernel_goal = resample_goal(kernel_rng, kernel, 1.5, goal_keepout)
        assert (reference_goal is None) == (kernel_goal is None)
        if reference_goal is not None:
            np.testing.assert_array_equal(kernel_goal, reference_goal)
        np.testing.assert_array_equal(kernel.positions, reference.positions)
        assert_same_state(reference_rng, kernel_rng)
        outcomes.add(reference_goal is None)
    if goal_keepout == 0.5:
        assert outcomes == {True}, "the 0.5 keep-out goal fits nowhere"


def test_kernel_layout_error_after_all_attempts_leaves_the_same_state():
    """An impossible layout (the goal can never be 0.705 from the agent) fails all 10,000 attempts alike."""
    spec = dataclasses.replace(task_spec("Goal", 0), extents=0.5)
    reference_rng, kernel_rng = np.random.RandomState(3), np.random.RandomState(3)
    with pytest.raises(LayoutError):
        sample_layout_python(reference_rng, spec)
    with pytest.raises(LayoutError):
        sample_layout(kernel_rng, spec)
    assert_same_state(reference_rng, kernel_rng)


def test_python_path_is_used_without_the_kernel(monkeypatch):
    monkeypatch.setattr(layout, "USE_KERNEL", False)
    spec = task_spec("Button", 1)
    reference_rng, fallback_rng = np.random.RandomState(7), np.random.RandomState(7)
    assert_same_layout(sample_layout_python(reference_rng, spec), sample_layout(fallback_rng, spec))
    assert_same_state(reference_rng, fallback_rng)
