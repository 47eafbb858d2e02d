"""In-memory validation, merging (Table 4's 45-trajectory mixture) and the 2IWIL cost filter."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from datatools import make_dataset, make_trajectory

from safeil.data import (
    BoundsError,
    EmptyDatasetError,
    EnvironmentMismatchError,
    LengthError,
    MetadataError,
    NonFiniteError,
    filter_by_episode_cost,
    merge_datasets,
    select_by_episode_cost,
)


def test_two_iwil_filter_keeps_trajectories_with_cost_at_most_d0():
    costs = [[0.0] * 10, [1.0] * 25, [1.0] * 26, [1.0] * 10 + [0.0] * 5]  # episode costs 0, 25, 26, 10
    dataset = make_dataset([make_trajectory(len(c), expert=f"e{i}", costs=c) for i, c in enumerate(costs)])
    kept = filter_by_episode_cost(dataset, cost_limit=25.0)
    assert kept.experts() == ["e0", "e1", "e3"]
    assert kept.episode_costs().tolist() == [0.0, 25.0, 10.0]
    assert kept.metadata["filtered_by_episode_cost"] == 25.0
    assert filter_by_episode_cost(dataset, cost_limit=9.0).experts() == ["e0"]
    with pytest.raises(ValueError, match="cost_limit must be finite and >= 0, got -1"):
        filter_by_episode_cost(dataset, -1.0)


def test_two_iwil_filter_with_no_safe_trajectory_is_empty():
    dataset = make_dataset([make_trajectory(5, costs=[1.0] * 5)])
    with pytest.raises(EmptyDatasetError, match=r"no trajectory has episode cost <= 4 \(the lowest is 5\)"):
        filter_by_episode_cost(dataset, 4.0)


def test_select_keeps_costs_in_the_half_open_range():
    costs = [[0.0] * 10, [1.0] * 25, [1.0] * 26, [1.0] * 10 + [0.0] * 5, [1.0] * 40]  # 0, 25, 26, 10, 40
    dataset = make_dataset([make_trajectory(len(c), expert=f"e{i}", costs=c) for i, c in enumerate(costs)])
    unsafe = select_by_episode_cost(dataset, above=25.0)
    assert unsafe.experts() == ["e2", "e4"]
    assert unsafe.metadata["selected_by_episode_cost"] == {"above": 25.0, "at_most": None}
    assert select_by_episode_cost(dataset, above=10.0, at_most=26.0).episode_costs().tolist() == [25.0, 26.0]
    assert select_by_episode_cost(dataset, at_most=10.0).experts() == ["e0", "e3"]
    with pytest.raises(EmptyDatasetError, match=r"no trajectory has episode cost > 40 \(the highest is 40\)"):
        select_by_episode_cost(dataset, above=40.0)
    with pytest.raises(ValueError, match="needs a bound"):
        select_by_episode_cost(dataset)
    with pytest.raises(ValueError, match="above must be finite and >= 0, got nan"):
        select_by_episode_cost(dataset, above=float("nan"))


def test_merge_of_three_experts_gives_45_trajectories_with_provenance():
    per_expert = [
        make_dataset(
            [make_trajectory(8, expert=f"expert-{e}", seed=100 * e + k, rng_seed=100 * e + k) for k in range(15)],
            label_limit=25.0,
        )
        for e in (1, 2, 3)
    ]
    merged = merge_datasets(per_expert, names=["a.h5", "b.h5", "c.h5"])
    assert merged.num_trajectories == 45
    assert merged.experts() == ["expert-1"] * 15 + ["expert-2"] * 15 + ["expert-3"] * 15
    assert [t.seed for t in merged.trajectories][14:17] == [114, 200, 201]
    assert [source["name"] for source in merged.metadata["sources"]] == ["a.h5", "b.h5", "c.h5"]
    assert merged.metadata["label_limit"] == 25.0
    expected_costs = np.concatenate([d.episode_costs() for d in per_expert])
    assert np.array_equal(merged.episode_costs(), expected_costs)


def test_merge_rejects_another_environment():
    first = make_dataset([make_trajectory(4)])
    other = make_dataset([make_trajectory(4)], env_id="CarGoal1-v0")
    with pytest.raises(EnvironmentMismatchError, match="cannot merge b.h5 with a.h5: the dataset was recorded on"):
        merge_datasets([first, other], names=["a.h5", "b.h5"])
    with pytest.raises(EmptyDatasetError):
        merge_datasets([])


def test_state_action_pairs_leave_out_the_final_observation():
    first, second = make_trajectory(3, rng_seed=1), make_trajectory(2, rng_seed=2)
    observations, actions = make_dataset([first, second]).state_action_pairs()
    assert observations.shape == (5, 3) and actions.shape == (5, 2)
    assert np.array_equal(observations[3], second.observations[0])
    assert np.array_equal(actions[:3], first.actions)


@pytest.mark.parametrize(
    ("change", "error", "message"),
    [
        ({"costs": np.array([0.0, -1.0, 0.0])}, BoundsError, "costs must be >= 0, got -1.0 at step 1"),
        ({"rewards": np.array([0.0, np.inf, 0.0])}, NonFiniteError, "rewards has a non-finite value inf"),
        ({"truncations": np.array([True, False, True])}, MetadataError, "truncated at step 0, before its last step 2"),
        ({"truncations": np.zeros(3, bool)}, MetadataError, "neither terminated nor truncated"),
        ({"terminations": np.zeros(2, bool)}, LengthError, "terminations has length 2 but actions has length 3"),
        ({"expert": ""}, MetadataError, "expert must be a non-empty string"),
    ],
)
def test_invalid_trajectory_names_its_index_and_problem(change, error, message):
    good = make_trajectory(3)
    with pytest.raises(error, match=rf"trajectory 1: .*{message}"):
        make_dataset([good, dataclasses.replace(good, **change)])


def test_observation_outside_its_bounds_is_a_bounds_error():
    trajectory = make_trajectory(3)
    observations = trajectory.observations.copy()
    observations[2, 2] = 6.0  # the third component lies in [-5, 5]
    with pytest.raises(BoundsError, match=r"trajectory 0: observations\[2, 2\] = 6.0 lies outside"):
        make_dataset([dataclasses.replace(trajectory, observations=observations)])


def test_dataset_without_trajectories_is_empty():
    with pytest.raises(EmptyDatasetError, match="the dataset has no trajectories"):
        make_dataset([])
