"""One message per bad value: the commands' option converters and the configs say the same thing
(``safeil.checks``), and ``safeil train`` refuses a bad option before it builds any data."""

from __future__ import annotations

from pathlib import Path

import pytest

from safeil.algos.config import OnPolicyConfig
from safeil.algos.imitation import make_imitation_config
from safeil.cli import main

SEED_MESSAGE = "must be an integer in [0, 4294967295], got -1"


@pytest.mark.parametrize(
    "command",
    [
        ["train", "--seed", "-1"],
        ["expert", "train", "--out", "unused", "--seed", "-1"],
        ["eval", "unused", "--seed", "-1"],
        ["data", "collect", "unused", "--out", "unused.h5", "--seed", "-1"],
    ],
)
def test_every_command_gives_the_seed_message(command, capsys: pytest.CaptureFixture[str]):
    with pytest.raises(SystemExit) as stopped:
        main(command)
    assert stopped.value.code == 2
    assert f"argument --seed: {SEED_MESSAGE}" in capsys.readouterr().err


def test_the_configs_give_the_same_message():
    with pytest.raises(ValueError) as imitation:
        make_imitation_config("lgail", "unused.h5", seed=-1)
    with pytest.raises(ValueError) as expert:
        OnPolicyConfig(algorithm="trpo-lag", env_id="toy", seed=-1)
    assert str(imitation.value) == str(expert.value) == f"seed {SEED_MESSAGE}"


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--cost-limit", "-3", "must be finite and >= 0, got -3.0"),
        ("--num-envs", "0", "must be an integer >= 1, got 0"),
        ("--steps-per-epoch", "ten", "must be an integer, got 'ten'"),
        ("--bc-epochs", "-1", "must be an integer >= 0, got -1"),
    ],
)
def test_train_and_expert_train_agree(option, value, message, capsys: pytest.CaptureFixture[str]):
    for command in (["train"], ["expert", "train", "--out", "unused"]):
        if option == "--bc-epochs" and command != ["train"]:
            continue
        with pytest.raises(SystemExit):
            main([*command, option, value])
        assert f"argument {option}: {message}" in capsys.readouterr().err


def test_train_refuses_a_bad_option_before_building_the_shipped_data(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
):
    monkeypatch.setenv("SAFEIL_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    # --cost-margin is checked by the config, not the parser: the shipped mixture must not be built first.
    assert main(["train", "--cost-margin", "1.5", "--no-confidence"]) != 0
    assert "cost_margin must be a fraction in [0, 1), got 1.5" in capsys.readouterr().err
    assert not (tmp_path / "cache").exists() or not any((tmp_path / "cache").rglob("*.h5"))
