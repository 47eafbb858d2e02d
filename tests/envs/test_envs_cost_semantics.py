"""Cost semantics match the reference exactly wherever the state matches (docs/fidelity.md, "Cost
semantics"). benchmarks/reference_data/cost_states.json.gz holds, for every task, states the reference
reached in real episodes (the fidelity benchmark's goal-seeker, or open-loop-1 for Doggo), right after a
step, with the cost terms the reference reported for that step; most were chosen where a cost fired.
Each state is loaded into safeil (same reset seed, so the same layout) and safeil's cost rule must give
every term exactly."""

from __future__ import annotations

import gzip
import json
import sys
from collections import defaultdict
from pathlib import Path

import gymnasium as gym
import pytest

import safeil  # noqa: F401

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
import fidelity  # noqa: E402

with gzip.open(ROOT / "benchmarks" / "reference_data" / "cost_states.json.gz", "rt") as handle:
    SAMPLES = json.load(handle)["samples"]
BY_TASK: dict[str, list[dict]] = defaultdict(list)
for sample in SAMPLES:
    BY_TASK[sample["task"]].append(sample)


# Doggo walks about 0.5 m under the open-loop gaits, so on these tasks no sampled state had a cost; their
# cost terms are the same rules as on Point and Car (hazards, vases, pillars), which have such states.
NO_COSTLY_STATES = {"DoggoGoal2", "DoggoPush1", "DoggoPush2"}


def test_every_task_has_recorded_states_with_costs():
    assert sorted(BY_TASK) == sorted(fidelity.ALL_TASKS)
    constrained = [task for task in BY_TASK if not task.endswith("0") and task not in NO_COSTLY_STATES]
    missing = [task for task in constrained if not any(s["terms"].get("cost_sum") for s in BY_TASK[task])]
    assert not missing


@pytest.mark.parametrize("task", sorted(BY_TASK))
def test_cost_terms_equal_the_reference_at_its_states(task):
    env = gym.make(f"safeil/{task}-v0")
    engine = env.unwrapped.engine
    for sample in BY_TASK[task]:
        env.reset(seed=sample["seed"])
        before = None if sample["button_before"] is None else tuple(sample["button_before"])
        ours = fidelity.evaluate_costs(engine, sample["after"], before)
        assert ours == sample["terms"], f"{task} seed {sample['seed']} step {sample['step']}"
    env.close()
