"""``--config FILE`` for ``safeil train`` and ``safeil expert train``: a run's own record reproduces it,
a partial TOML file is completed from its recipe, run options given beside it win, and the options that
shape the algorithm are refused beside it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from safeil.algos.config import config_to_dict, make_config
from safeil.algos.imitation_recipes import LGAIL_PID_GAINS, RECOMMENDED_BC_EPOCHS
from safeil.algos.runs import read_progress
from safeil.cli import main
from safeil.data.format import write_dataset
from safeil.envs.toy_expert import toy_dataset

TINY_EXPERT = [
    "--env", "toy", "--cost-limit", "1", "--num-envs", "4", "--steps-per-epoch", "400", "--steps", "800",
    "--hidden-sizes", "16,16", "--no-tensorboard", "--no-progress",
]  # fmt: skip
TIMING = ("time_", "steps_per_second")


def _rows_without_timing(run: Path) -> list[dict[str, float]]:
    return [{key: value for key, value in row.items() if not key.startswith(TIMING)} for row in read_progress(run)]


def test_an_expert_runs_record_reproduces_it(tmp_path: Path):
    assert main(["expert", "train", *TINY_EXPERT, "--seed", "3", "--out", str(tmp_path / "a")]) == 0
    config = tmp_path / "a" / "config.json"
    assert main(["expert", "train", "--config", str(config), "--out", str(tmp_path / "b"), "--no-progress"]) == 0
    assert (tmp_path / "b" / "config.json").read_text() == config.read_text()
    assert _rows_without_timing(tmp_path / "b") == _rows_without_timing(tmp_path / "a")


def test_a_partial_toml_takes_the_rest_from_its_algorithm_and_options_win(tmp_path: Path):
    file = tmp_path / "expert.toml"
    file.write_text(
        'algorithm = "ppo-lag"\nenv_id = "toy"\ncost_limit = 1.5\nnum_envs = 4\nsteps_per_epoch = 400\n'
        "total_steps = 800\nhidden_sizes = [16, 16]\nseed = 1\n"
    )
    out = tmp_path / "run"
    assert main(["expert", "train", "--config", str(file), "--seed", "7", "--out", str(out), "--no-progress"]) == 0
    expected = make_config(
        "ppo-lag", env_id="toy", cost_limit=1.5, num_envs=4, steps_per_epoch=400, total_steps=800,
        hidden_sizes=(16, 16), seed=7,
    )  # fmt: skip
    assert json.loads((out / "config.json").read_text()) == json.loads(json.dumps(config_to_dict(expected)))


def test_train_completes_a_partial_file_from_the_recipe(tmp_path: Path):
    data = write_dataset(toy_dataset(2), tmp_path / "toy.h5")
    file = tmp_path / "lgail.toml"
    file.write_text(
        f'recipe = "lgail"\ndata_path = "{data}"\nevaluation_episodes = 4\n'
        "[generator]\n"
        'env_id = "toy"\ncost_limit = 2.0\ntotal_steps = 800\nnum_envs = 4\nsteps_per_epoch = 400\n'
        "confidence = false\n"
    )
    out = tmp_path / "run"
    command = ["train", "--config", str(file), "--out", str(out), "--no-progress", "--no-tensorboard"]
    assert main([*command, "--seed", "5"]) == 0
    record = json.loads((out / "imitation.json").read_text())
    generator = record["generator"]
    assert generator["confidence"] is None and generator["seed"] == 5 and generator["env_id"] == "toy"
    multiplier = generator["multiplier"]
    assert multiplier["kind"] == "pid"
    assert (multiplier["proportional_gain"], multiplier["integral_gain"], multiplier["derivative_gain"]) == (
        LGAIL_PID_GAINS
    )
    assert record["behavior_cloning"]["epochs"] == RECOMMENDED_BC_EPOCHS
    assert not (out / "delivery.json").exists()  # no confidence: the final policy is delivered

    again = tmp_path / "again"
    assert main(["train", "--config", str(out / "imitation.json"), "--out", str(again), "--no-progress"]) == 0
    assert (again / "imitation.json").read_text() == (out / "imitation.json").read_text()


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--config", "{dir}/c.yaml"], "c.yaml: expected a .toml or .json file"),
        (["--config", "{dir}/absent.toml"], "absent.toml: no such file"),
        (["--config", "{dir}/c.toml", "--algo", "gail"], "set --algo in the file instead"),
        (["--config", "{dir}/c.toml", "--resume"], "a run continues as recorded; leave out --config"),
        (["--config", "{dir}/bad.toml"], "bad.toml: not valid TOML"),
        (["--config", "{dir}/unknown.toml"], "unknown imitation config keys ['learning_rate']"),
    ],
)
def test_config_file_errors_name_the_problem(tmp_path: Path, capsys, arguments, message):
    (tmp_path / "c.toml").write_text('recipe = "lgail"\n')
    (tmp_path / "bad.toml").write_text("recipe = \n")
    (tmp_path / "unknown.toml").write_text("learning_rate = 1\n")
    command = ["train", *(argument.format(dir=tmp_path) for argument in arguments), "--out", str(tmp_path / "r")]
    assert main(command) == 2
    assert message in capsys.readouterr().err
