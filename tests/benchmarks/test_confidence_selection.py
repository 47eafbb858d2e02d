"""The delivery replay (benchmarks/confidence_selection.py) against a delivery played in full: replaying a
recorded run with a fallback test gives what ``deliver`` gives when it plays every episode again."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

from safeil.algos.delivery import deliver
from safeil.algos.imitation import make_imitation_config, train_imitation
from safeil.algos.runs import DELIVERY_FILE
from safeil.data.format import write_dataset
from safeil.envs import make_vector
from safeil.envs.toy_expert import toy_dataset
from safeil.rl.confidence import ConfidenceConfig

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))
import confidence_selection  # noqa: E402


def test_a_replayed_fallback_is_the_delivery_played_in_full(tmp_path: Path) -> None:
    confidence = ConfidenceConfig(level=0.9, test_episodes=8, candidates=3, candidate_window=1.0, selection_episodes=4)
    data = write_dataset(toy_dataset(4), tmp_path / "toy.h5")
    settings = {"env_id": "toy", "num_envs": 4, "steps_per_epoch": 400, "total_steps": 2000, "seed": 5}
    run = tmp_path / "run"
    config = make_imitation_config(
        "lgail", data, cost_limit=0.5, evaluation_episodes=4, confidence=confidence, **settings
    )
    train_imitation(config, run, env=make_vector("toy", 4), tensorboard=False)  # the env the replay builds
    recorded = json.loads((run / DELIVERY_FILE).read_text())
    assert not recorded["certified"]  # at d0 = 0.5 the toy policies fail: the fallback has work to do

    replayed = confidence_selection.replay(run, 1.0, 3, 0.25)
    # Its first test is the recorded one, reused (at the new level); its fallback is played.
    assert replayed["tests"][0]["epoch"] == recorded["chosen_epoch"]
    assert replayed["tests"][0]["test"] == recorded["test"]
    full_copy = tmp_path / "full"
    shutil.copytree(run, full_copy)
    full = deliver(
        full_copy,
        make_vector("toy", 4),
        ConfidenceConfig(**{**recorded["confidence"], "fallback_share": 0.25}),
        0.5,
        5,
        5,
    )
    assert len(full["tests"]) == 2
    assert [(test["epoch"], test["level"]) for test in replayed["tests"]] == [
        (test["epoch"], test["level"]) for test in full["tests"]
    ]
    for mine, theirs in zip(replayed["tests"], full["tests"], strict=True):
        assert mine["test"] == pytest.approx(theirs["test"])
        assert mine["cost_upper_bound"] == pytest.approx(theirs["cost_upper_bound"])
    assert replayed["chosen_epoch"] == full["chosen_epoch"]
