"""benchmarks/hazard_trace.py: the steps it counts inside hazards, from the positions it traces, against the
cost the environment reports (PointGoal1's cost is its hazards' alone), episode by episode."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from safeil.algos.evaluation import evaluate_policy, load_policy
from safeil.envs import make_vector

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
import hazard_trace  # noqa: E402

EXPERT = ROOT / "src" / "safeil" / "experts" / "PointGoal1-v0" / "expert-1.pt"


def test_the_steps_traced_inside_hazards_are_the_reported_cost_and_the_episodes_are_safeil_evals() -> None:
    result, trace, radius = hazard_trace.play(EXPERT, episodes=8, seed=123, stochastic=True, num_envs=4)
    assert radius == 0.2  # docs/tasks.md: PointGoal1's hazards have radius 0.2
    # The episodes are the ones `safeil eval --seed 123 --stochastic --num-envs 4` plays.
    policy, _ = load_policy(EXPERT, deterministic=False, rng=np.random.default_rng(123))
    plain = evaluate_policy(make_vector("PointGoal1-v0", 4), policy, 8, 25.0, seed=123)
    assert np.array_equal(plain.costs, result.costs) and np.array_equal(plain.sub_envs, result.sub_envs)
    rows = hazard_trace.costly_episodes(result, trace, radius, min_cost=0.0)
    assert [row["episode"] for row in rows] == list(range(8))
    assert sum(row["cost"] for row in rows) > 0  # the expert touches hazards: the check below has work
    for row in rows:
        # Every cost step but possibly the episode's last (its end position is not traced) is counted.
        assert row["cost"] - 1 <= row["steps_inside"] <= row["cost"]
        if row["steps_inside"]:
            assert row["displacement_from_first"] <= row["path_length_from_first"]


def test_rewards_are_averaged_in_bands_of_the_hazard_radius() -> None:
    distances = np.array([[0.1, 0.2], [0.3, 0.5], [1.0, 0.79]])  # [T=3, N=2]; in radii of 0.2: 0.5 1 / 1.5 2.5 / 5 3.95
    trace = hazard_trace.Trace(
        np.zeros((3, 2, 2)), distances, np.zeros((3, 2)), np.zeros((3, 2, 1)), np.zeros((3, 2, 1))
    )
    rewards = np.array([[1.0, 3.0], [2.0, 4.0], [7.0, 6.0]])
    bands = hazard_trace.rewards_by_distance(rewards, trace, 0.2, np.ones((3, 2), dtype=bool))
    assert [(band["steps"], band["reward_mean"]) for band in bands] == [(2, 2.0), (1, 2.0), (2, 5.0), (1, 7.0)]
    only_first = np.zeros((3, 2), dtype=bool)
    only_first[:, 0] = True
    bands = hazard_trace.rewards_by_distance(rewards, trace, 0.2, only_first)
    assert [band["reward_mean"] for band in bands] == [1.0, 2.0, None, 7.0]
