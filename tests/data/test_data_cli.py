"""``safeil data`` end to end with scripted experts standing in for trained checkpoints."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

import safeil.data.collect
import safeil.data.recipes
from safeil.cli import build_parser, main
from safeil.data import read_dataset
from safeil.data.collect import Expert

TURN_RATES = {"expert-1": 0.0, "expert-2": -0.5, "expert-3": 0.3}


def scripted_expert(path, name=None, env_id=None, stochastic=False, seed=0):
    """Stands in for ``load_expert``: drives ahead at full speed, turning at the expert's own rate."""
    name = name or path.name
    turn = TURN_RATES[name]
    return Expert(
        name=name,
        env_id=env_id or "PointGoal1-v0",
        policy=lambda observations: np.tile([1.0, turn], (observations.shape[0], 1)),
        info={"checkpoint": str(path), "checkpoint_env_id": "PointGoal1-v0"},
    )


@pytest.fixture
def scripted(monkeypatch):
    monkeypatch.setattr(safeil.data.collect, "load_expert", scripted_expert)
    monkeypatch.setattr(safeil.data.recipes, "load_expert", scripted_expert)


def collect(tmp_path, name, seed, safe=10, unsafe=5, extra=()):
    out = tmp_path / f"{name}.h5"
    code = main(
        [
            "data", "collect", "--expert", str(tmp_path / name), "--safe", str(safe), "--unsafe", str(unsafe),
            "--label-limit", "0", "--max-episodes", "200", "--seed", str(seed), "--num-envs", "8",
            "--max-episode-steps", "100", "--out", str(out), "--no-progress", *extra,
        ]
    )  # fmt: skip
    return code, out


def test_collect_merge_info_builds_the_45_trajectory_mixture(tmp_path, scripted, capsys):
    files = []
    for index, name in enumerate(TURN_RATES):
        code, out = collect(tmp_path, name, seed=1000 * index)
        assert code == 0
        files.append(out)
    merged_path = tmp_path / "mixture.h5"
    assert main(["data", "merge", *map(str, files), "--out", str(merged_path), "--expect", "45"]) == 0
    merged = read_dataset(merged_path)
    assert merged.num_trajectories == 45
    assert merged.experts() == ["expert-1"] * 15 + ["expert-2"] * 15 + ["expert-3"] * 15
    assert int(np.sum(merged.episode_costs() <= 0)) == 30 and int(np.sum(merged.episode_costs() > 0)) == 15
    assert [t.seed for t in merged.trajectories if t.expert == "expert-3"][0] >= 2000
    assert merged.metadata["label_limit"] == 0.0

    capsys.readouterr()
    assert main(["data", "info", str(merged_path)]) == 0
    text = capsys.readouterr().out
    assert "45 trajectories, 4500 steps; per expert: expert-1 15, expert-2 15, expert-3 15" in text
    assert "label limit 0: 30 safe (cost <= limit), 15 unsafe" in text
    assert "episode cost histogram" in text
    assert main(["data", "info", str(merged_path), "--json", "--label-limit", "1000"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["safe"] == 45 and sum(summary["cost_histogram"]["counts"]) == 45
    assert [row["episode_cost"] for row in summary["trajectories"]] == merged.episode_costs().tolist()


def test_merge_expectation_mismatch_fails(tmp_path, scripted, capsys):
    _, out = collect(tmp_path, "expert-1", seed=0, safe=1, unsafe=1)
    assert main(["data", "merge", str(out), "--out", str(tmp_path / "m.h5"), "--expect", "45"]) == 2
    assert "the merged dataset has 2 trajectories, --expect says 45" in capsys.readouterr().err
    assert not (tmp_path / "m.h5").exists()


def test_select_above_the_label_limit_keeps_the_unsafe_trajectories(tmp_path, scripted, capsys):
    _, out = collect(tmp_path, "expert-1", seed=0, safe=3, unsafe=2)
    unsafe_path = tmp_path / "unsafe.h5"
    assert main(["data", "select", str(out), "--above", "0", "--out", str(unsafe_path), "--expect", "2"]) == 0
    unsafe = read_dataset(unsafe_path)
    assert unsafe.num_trajectories == 2 and bool(np.all(unsafe.episode_costs() > 0))
    assert main(["data", "select", str(out), "--at-most", "0", "--out", str(tmp_path / "safe.h5")]) == 0
    assert read_dataset(tmp_path / "safe.h5").num_trajectories == 3
    capsys.readouterr()
    assert main(["data", "select", str(out), "--above", "0", "--out", str(tmp_path / "x.h5"), "--expect", "15"]) == 2
    assert "the selection has 2 trajectories, --expect says 15" in capsys.readouterr().err
    assert main(["data", "select", str(out), "--out", str(tmp_path / "x.h5")]) == 2
    assert "give --above, --at-most or both" in capsys.readouterr().err
    assert not (tmp_path / "x.h5").exists()


def test_collect_reports_a_kind_that_is_too_rare(tmp_path, scripted, capsys):
    code = main(
        [
            "data", "collect", "--expert", str(tmp_path / "expert-3"), "--safe", "1", "--unsafe", "5",
            "--label-limit", "1000", "--max-episodes", "8", "--num-envs", "4", "--max-episode-steps", "20",
            "--out", str(tmp_path / "x.h5"), "--no-progress",
        ]
    )  # fmt: skip
    assert code == 2
    error = capsys.readouterr().err
    assert "kept 1/1 safe and 0/5 unsafe" in error and "unsafe episodes (cost > 1000) are too rare" in error
    assert not (tmp_path / "x.h5").exists()


def test_build_recipe_from_a_json_recipe(tmp_path, scripted, capsys):
    recipe = {
        "name": "tiny",
        "env_id": "PointGoal1-v0",
        "label_limit": 0.0,
        "safe_per_expert": 2,
        "unsafe_per_expert": 1,
        "max_episodes_per_expert": 64,
        "num_envs": 8,
        "stochastic": False,
        "max_episode_steps": 50,
        "experts": [
            {"name": "expert-1", "checkpoint": "experts/one", "seed": 0},
            {"name": "expert-2", "checkpoint": "experts/two", "seed": 500},
        ],
    }
    recipe_path = tmp_path / "tiny.json"
    recipe_path.write_text(json.dumps(recipe))
    out = tmp_path / "tiny.h5"
    assert main(["data", "build-recipe", str(recipe_path), "--out", str(out), "--experts-root", str(tmp_path)]) == 0
    dataset = read_dataset(out)
    assert dataset.experts().count("expert-1") == 3 and dataset.experts().count("expert-2") == 3
    assert dataset.metadata["recipe"]["name"] == "tiny"
    assert dataset.metadata["sources"][1]["metadata"]["expert_info"]["checkpoint"] == str(tmp_path / "experts/two")
    assert min(t.seed for t in dataset.trajectories if t.expert == "expert-2") >= 500


def test_recipe_lists_and_prints_the_pointgoal1_mixture(capsys):
    assert main(["data", "recipe"]) == 0
    assert "3 experts x (10 safe + 5 unsafe) = 45 trajectories, label limit 25" in capsys.readouterr().out
    assert main(["data", "recipe", "PointGoal1-v0-mixture"]) == 0
    assert json.loads(capsys.readouterr().out)["label_limit"] == 25.0


def test_info_on_a_damaged_file_names_the_file(tmp_path, capsys):
    path = tmp_path / "broken.h5"
    path.write_bytes(b"safeil.expert_dataset\n")
    assert main(["data", "info", str(path)]) == 2
    assert f"{path}: the file is truncated" in capsys.readouterr().err


def test_every_data_option_has_help():
    parser = build_parser()
    data_parser = next(action for action in parser._actions if isinstance(action, argparse._SubParsersAction)).choices[
        "data"
    ]
    commands = next(a for a in data_parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    expected = {"collect", "merge", "select", "info", "build-recipe", "recipe", "export-minari", "import-minari"}
    assert set(commands) == expected
    for name, command in commands.items():
        for action in command._actions:
            if not isinstance(action, argparse._HelpAction):
                assert action.help, f"safeil data {name} {action.dest} has no help text"
