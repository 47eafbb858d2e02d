"""``safeil expert train`` and ``safeil eval`` end to end on the toy task (a SIGKILLed run resuming bit-identically:
tests/faults/test_datasets_and_kills.py)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from safeil.algos.runs import read_progress
from safeil.cli import main

TINY = [
    "--env", "toy", "--cost-limit", "1", "--num-envs", "4", "--steps-per-epoch", "400",
    "--hidden-sizes", "16,16", "--no-tensorboard", "--no-progress",
]  # fmt: skip


def test_train_then_eval(tmp_path, capsys, monkeypatch, torch_thread_recorder):  # type: ignore[no-untyped-def]
    assert main(["expert", "train", *TINY, "--steps", "8e2", "--out", str(tmp_path / "run")]) == 0
    assert len(read_progress(tmp_path / "run")) == 2
    # The episodes depend on torch's thread count (float rounding); eval plays them on one thread, as
    # training and the sweep do, whatever the process was given.
    import safeil.algos.evaluation as evaluation

    real_load = evaluation.load_policy

    def recording_load(*args, **kwargs):  # type: ignore[no-untyped-def]
        policy, metadata = real_load(*args, **kwargs)
        return torch_thread_recorder.wrap(policy), metadata

    monkeypatch.setattr(evaluation, "load_policy", recording_load)
    threads = []
    for extra in ([], ["--torch-threads", "2"]):
        assert main(["eval", str(tmp_path / "run"), "--episodes", "6", *extra]) == 0
        threads.append(set(torch_thread_recorder.seen))
        torch_thread_recorder.seen.clear()
    assert threads == [{1}, {2}]
    output = capsys.readouterr().out
    assert "return" in output and "+-" in output and "within cost limit 1" in output


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--cost-limit", "-3"], "argument --cost-limit: must be finite and >= 0, got -3.0"),
        (["--cost-limit", "nan"], "argument --cost-limit: must be finite and >= 0, got nan"),
        (["--algo", "sac"], "unknown algorithm 'sac'"),
        (["--cost-margin", "1.5"], "cost_margin must be a fraction in [0, 1), got 1.5"),
    ],
)
def test_bad_configs_are_clear_errors(tmp_path, capsys, arguments, message):
    try:  # the parser's checks exit (argparse), the config's return 2: both say what was wrong
        status = main(["expert", "train", *TINY, "--steps", "400", "--out", str(tmp_path), *arguments])
    except SystemExit as stopped:
        status = stopped.code
    assert status == 2
    assert message in capsys.readouterr().err


def test_eval_on_an_env_with_other_dimensions_is_a_clear_error(tmp_path: Path, capsys):
    assert main(["expert", "train", *TINY, "--steps", "400", "--out", str(tmp_path / "run")]) == 0
    assert main(["eval", str(tmp_path / "run"), "--episodes", "1", "--env", "PointGoal1-v0"]) == 2
    error = capsys.readouterr().err
    assert "observation_dim 60" in error and "the checkpoint (toy) has observation_dim 6" in error


def test_eval_writes_one_csv_row_per_episode(tmp_path: Path, capsys):
    assert main(["expert", "train", *TINY, "--steps", "400", "--out", str(tmp_path / "run")]) == 0
    capsys.readouterr()
    table = tmp_path / "out" / "episodes.csv"
    arguments = ["eval", str(tmp_path / "run"), "--episodes", "7", "--num-envs", "3", "--cost-limit", "2", "--json"]
    assert main([*arguments, "--episodes-csv", str(table)]) == 0
    summary = json.loads(capsys.readouterr().out)
    rows = list(csv.DictReader(table.open()))
    assert len(rows) == 7
    # 7 episodes over 3 sub-environments: quotas 3, 2, 2, each counted from 0 on its sub-environment.
    per_sub_env: dict[str, list[int]] = {}
    for row in rows:
        per_sub_env.setdefault(row["sub_env"], []).append(int(row["sub_env_episode"]))
    assert per_sub_env == {"0": [0, 1, 2], "1": [0, 1], "2": [0, 1]}
    costs = [float(row["cost"]) for row in rows]
    assert [int(row["within_limit"]) for row in rows] == [int(cost <= 2) for cost in costs]
    assert sum(costs) / 7 == pytest.approx(summary["cost_mean"], abs=1e-12)
    assert sum(float(row["return"]) for row in rows) / 7 == pytest.approx(summary["return_mean"], abs=1e-12)
    assert all(int(row["length"]) > 0 for row in rows)
    # The same episodes as without the file: the table changes nothing.
    assert main(arguments) == 0
    assert json.loads(capsys.readouterr().out) == summary


def test_eval_refuses_a_directory_for_the_episode_table(tmp_path: Path, capsys):
    assert main(["eval", str(tmp_path), "--episodes", "1", "--episodes-csv", str(tmp_path)]) == 2
    assert f"--episodes-csv {tmp_path} is a directory" in capsys.readouterr().err


def test_eval_missing_checkpoint(tmp_path: Path, capsys):
    assert main(["eval", str(tmp_path), "--episodes", "1"]) == 2
    assert "no checkpoint" in capsys.readouterr().err
