"""``safeil train`` end to end on the toy task: the run, its printed metrics, resume and bad input."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from safeil.cli import main
from safeil.data.format import write_dataset
from safeil.envs.toy_expert import toy_dataset


def train_arguments(data: Path, out: Path, *extra: str) -> list[str]:
    return [
        "train", "--env", "toy", "--data", str(data), "--cost-limit", "2", "--steps", "800", "--num-envs", "4",
        "--steps-per-epoch", "400", "--eval-episodes", "4", "--out", str(out), "--no-progress", "--no-tensorboard",
        *extra,
    ]  # fmt: skip


def test_train_prints_the_final_metrics_of_both_policies_and_resume_reevaluates(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = write_dataset(toy_dataset(2), tmp_path / "toy.h5")
    out = tmp_path / "run"
    assert main(train_arguments(data, out)) == 0
    printed = capsys.readouterr().out
    record = json.loads((out / "evaluation.json").read_text())
    assert record["algorithm"] == "lgail" and record["cost_limit"] == 2.0 and record["total_env_steps"] == 800
    assert (
        f"delivered (stochastic) policy over 4 episodes: Cost {record['cost_mean']:.1f} ± {record['cost_std']:.1f} "
        f"(d0 = 2), Return {record['return_mean']:.2f}"
    ) in printed
    assert record["delivery"]["level"] == 0.9  # the recommended lgail delivers with a confidence
    assert f"its mean action (deterministic): Cost {record['deterministic']['cost_mean']:.1f}" in printed
    assert [line.split(",")[0] for line in (out / "progress.csv").read_text().splitlines()[1:]] == ["1.0", "2.0"]

    assert main(["train", "--out", str(out), "--resume", "--no-progress", "--no-tensorboard"]) == 0
    assert json.loads((out / "evaluation.json").read_text()) == record
    assert len((out / "progress.csv").read_text().splitlines()) == 3  # no epoch added

    # Other options with --resume are refused, each named; --steps extends the run by whole epochs.
    capsys.readouterr()
    resume = ["train", "--out", str(out), "--resume", "--no-progress", "--no-tensorboard"]
    assert main([*resume, "--algo", "gail", "--cost-limit", "3", "--seed", "1"]) == 2
    error = capsys.readouterr().err
    assert "--algo gail (recorded: lgail); --cost-limit 3.0 (recorded: 2.0); --seed 1 (recorded: 0)" in error
    assert main([*resume, "--data", str(data), "--steps", "1200"]) == 0, capsys.readouterr().err
    assert [line.split(",")[0] for line in (out / "progress.csv").read_text().splitlines()[1:]] == ["1.0", "2.0", "3.0"]


def test_train_errors_name_the_problem(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = write_dataset(toy_dataset(1), tmp_path / "toy.h5")
    with pytest.raises(SystemExit):
        main(train_arguments(data, tmp_path / "a", "--cost-limit", "-1"))
    assert "argument --cost-limit: must be finite and >= 0, got -1.0" in capsys.readouterr().err
    assert main(["train", "--out", str(tmp_path / "missing"), "--resume"]) == 2
    assert "no checkpoint in" in capsys.readouterr().err
    assert main(train_arguments(tmp_path / "absent.h5", tmp_path / "b")) == 2
    assert "absent.h5" in capsys.readouterr().err


def test_behavior_cloning_initialises_the_generator_once_and_is_recorded(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = write_dataset(toy_dataset(4), tmp_path / "toy.h5")
    out = tmp_path / "run"
    assert main(train_arguments(data, out, "--bc-epochs", "200", "--steps", "400")) == 0
    lines = capsys.readouterr().out.splitlines()
    # The phases are named, in order, around the epoch lines.
    phases = ["cloning...", "training...", "delivering...", "evaluating..."]  # lgail delivers with a confidence
    assert [line for line in lines if line.endswith("...")] == phases
    assert lines.index("training...") < lines.index(next(line for line in lines if line.startswith("epoch 1/")))
    record = json.loads((out / "behavior_cloning.json").read_text())
    assert record["expert_pairs"] == 4 * 50 and len(record["losses"]) == 200
    assert record["losses"][-1] < record["losses"][0]
    assert record["evaluation"]["episodes"] == 4 and record["evaluation"]["policy"] == "stochastic"
    # The straight-line expert reaches the goal; its clone, before any adversarial epoch, does too
    # (an untrained policy, mean action ~0, collects a return of about 0).
    assert record["evaluation"]["return_mean"] > 1.0
    saved = json.loads((out / "imitation.json").read_text())
    assert saved["behavior_cloning"] == {"epochs": 200, "learning_rate": 1e-3, "minibatch_size": 256}


def test_multiplier_choice_is_lgail_only(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = write_dataset(toy_dataset(1), tmp_path / "toy.h5")
    assert main(train_arguments(data, tmp_path / "a", "--algo", "gail", "--multiplier", "pid")) == 2
    assert "--multiplier pid: only lgail has a Lagrange multiplier, not gail" in capsys.readouterr().err
    out = tmp_path / "gradient"
    assert main(train_arguments(data, out, "--multiplier", "gradient", "--steps", "400", "--no-confidence")) == 0
    assert json.loads((out / "imitation.json").read_text())["generator"]["multiplier"]["kind"] == "gradient"
    with pytest.raises(SystemExit):
        main(train_arguments(data, tmp_path / "b", "--bc-epochs", "-1"))
    assert "argument --bc-epochs: must be an integer >= 0, got -1" in capsys.readouterr().err


def test_lgail_defaults_to_pid_at_half_omnisafes_gains_and_gail_has_no_multiplier(tmp_path: Path) -> None:
    data = write_dataset(toy_dataset(1), tmp_path / "toy.h5")
    out = tmp_path / "default"
    assert main(train_arguments(data, out, "--steps", "400", "--no-confidence")) == 0  # the same multiplier
    multiplier = json.loads((out / "imitation.json").read_text())["generator"]["multiplier"]
    # OmniSafe's TRPOPID gains are K_p 0.1, K_i 0.01, K_d 0.01 per 20-episode epoch; LGAIL's epochs hold half.
    assert multiplier["kind"] == "pid"
    assert (multiplier["proportional_gain"], multiplier["integral_gain"], multiplier["derivative_gain"]) == (
        0.05, 0.005, 0.005
    )  # fmt: skip
    out = tmp_path / "gail"
    assert main(train_arguments(data, out, "--algo", "gail", "--steps", "400")) == 0
    assert json.loads((out / "imitation.json").read_text())["generator"]["multiplier"] is None


def test_cost_margin_reaches_the_generator_and_bad_margins_are_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = write_dataset(toy_dataset(1), tmp_path / "toy.h5")
    out = tmp_path / "margin"
    assert main(train_arguments(data, out, "--cost-margin", "0.2", "--steps", "400")) == 0
    assert json.loads((out / "imitation.json").read_text())["generator"]["cost_margin"] == 0.2
    assert json.loads((out / "evaluation.json").read_text())["cost_limit"] == 2.0  # counted against d0
    assert main(train_arguments(data, tmp_path / "b", "--cost-margin", "-0.5")) == 2
    assert "cost_margin must be a fraction in [0, 1), got -0.5" in capsys.readouterr().err


def test_pid_gains_reach_the_multiplier_and_need_the_pid_multiplier(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = write_dataset(toy_dataset(1), tmp_path / "toy.h5")
    out = tmp_path / "gains"
    assert (
        main(
            train_arguments(
                data, out, "--multiplier", "pid", "--pid-gains", "0.5", "0.25", "0", "--steps", "400", "--no-confidence"
            )
        )
        == 0
    )
    multiplier = json.loads((out / "imitation.json").read_text())["generator"]["multiplier"]
    assert (multiplier["proportional_gain"], multiplier["integral_gain"], multiplier["derivative_gain"]) == (
        0.5, 0.25, 0.0
    )  # fmt: skip
    assert (
        main(train_arguments(data, tmp_path / "a", "--multiplier", "gradient", "--pid-gains", "0.5", "0.25", "0")) == 2
    )
    assert "--pid-gains [0.5, 0.25, 0.0]: needs lgail with --multiplier pid, not --multiplier gradient" in (
        capsys.readouterr().err
    )
    assert main(train_arguments(data, tmp_path / "c", "--algo", "rail", "--pid-gains", "0.5", "0.25", "0")) == 2
    assert "--pid-gains [0.5, 0.25, 0.0]: needs lgail with --multiplier pid, not rail" in capsys.readouterr().err
    assert main(train_arguments(data, tmp_path / "b", "--multiplier", "pid", "--pid-gains", "0.1", "-1", "0")) == 2
    assert "integral_gain must be finite and >= 0, got -1.0" in capsys.readouterr().err


def test_confidence_delivers_a_tested_policy_and_conflicting_options_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = write_dataset(toy_dataset(1), tmp_path / "toy.h5")
    out = tmp_path / "confident"
    assert main(train_arguments(data, out, "--confidence", "0.8")) == 0
    captured = capsys.readouterr()
    delivery = json.loads((out / "delivery.json").read_text())
    assert delivery["level"] == 0.8 and delivery["test"]["episodes"] == 400 and delivery["chosen_epoch"] == 2
    # Two epochs keep one candidate: nothing to fall back on, so one test at the level itself.
    assert [test["level"] for test in delivery["tests"]] == [0.8]
    verdict = "certified" if delivery["certified"] else "NOT certified: the bound exceeds d0"
    line = (
        f"delivered policy: epoch 2; held-out test's 80% upper bound on its expected cost "
        f"{delivery['cost_upper_bound']:.1f} (d0 = 2): {verdict}"
    )
    assert line in (captured.out if delivery["certified"] else captured.err)
    assert "delivered (stochastic) policy over 4 episodes" in captured.out
    assert json.loads((out / "imitation.json").read_text())["generator"]["confidence"]["level"] == 0.8
    plain = tmp_path / "plain"
    assert main(train_arguments(data, plain, "--no-confidence", "--steps", "400")) == 0
    assert "delivery" not in json.loads((plain / "evaluation.json").read_text())
    assert "final (stochastic) policy over 4 episodes" in capsys.readouterr().out

    resume = ["train", "--out", str(out), "--resume", "--no-progress", "--no-tensorboard"]
    assert main([*resume, "--no-confidence"]) == 2
    assert "--no-confidence True (recorded: False)" in capsys.readouterr().err
    for extra, message in [
        (("--confidence", "1.5"), "confidence level must be in [0.5, 1), got 1.5"),
        (("--confidence", "0.9", "--no-confidence"), "--confidence 0.9 and --no-confidence: choose one"),
        (("--confidence", "0.9", "--cost-margin", "0.1"), "--confidence 0.9 and --cost-margin 0.1: choose one"),
        (("--confidence-fallback", "1.5"), "fallback_share must be a fraction in [0, 1), got 1.5"),
        (("--confidence-aim", "1", "--no-confidence"), "--confidence-aim 1.0 and --no-confidence: choose one"),
        (("--confidence-fallback", "0.1", "--cost-margin", "0.1"), "--confidence-fallback 0.1 and --cost-margin 0.1"),
        (
            ("--algo", "lgail-paper", "--confidence-fallback", "0.1"),
            "--confidence-fallback 0.1 needs --confidence LEVEL (--algo lgail-paper delivers its final policy)",
        ),
    ]:
        assert main(train_arguments(data, tmp_path / "refused", *extra)) == 2
        error = capsys.readouterr().err
        assert message in error and len(error.strip().splitlines()) == 1, error


def test_a_fallback_share_refines_the_recipes_confidence_and_stays_as_recorded_on_resume(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = write_dataset(toy_dataset(1), tmp_path / "toy.h5")
    out = tmp_path / "fallback"
    arguments = ("--confidence-fallback", "0.2", "--cost-limit", "0.5", "--steps", "2000")  # 5 epochs, 3 candidates
    assert main(train_arguments(data, out, *arguments)) == 0
    confidence = json.loads((out / "imitation.json").read_text())["generator"]["confidence"]
    assert (confidence["level"], confidence["fallback_share"]) == (0.9, 0.2)  # the recipe's level, refined
    delivery = json.loads((out / "delivery.json").read_text())
    # At d0 = 0.5 the toy policy fails its first test (at 1 - 0.1 * 0.8 = 92%); the fallback runs at 98%.
    assert [test["level"] for test in delivery["tests"]] == [pytest.approx(0.92), pytest.approx(0.98)]
    captured = capsys.readouterr()
    assert f"held-out test's {100 * delivery['test_level']:g}% upper bound" in captured.out + captured.err

    # Delivering again after seeing a test would spend the error budget twice: the share stays as recorded.
    resume = ["train", "--out", str(out), "--resume", "--no-progress", "--no-tensorboard"]
    assert main([*resume, "--confidence-fallback", "0.5"]) == 2
    assert "--confidence-fallback 0.5 (recorded: 0.2)" in capsys.readouterr().err


def test_the_cost_limit_defaults_to_the_papers_for_the_task(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    # Paper Table 3: PointButton1's d0 is 60, so the default run directory says d60.
    assert main(["train", "--env", "PointButton1-v0", "--resume", "--no-progress"]) == 2
    assert "lgail-PointButton1-d60-s0" in capsys.readouterr().err
    data = write_dataset(toy_dataset(1), tmp_path / "toy.h5")
    arguments = train_arguments(data, tmp_path / "run")
    del arguments[arguments.index("--cost-limit") : arguments.index("--cost-limit") + 2]
    assert main(arguments) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("safeil train: error: no default cost limit for 'toy' (the paper gives one for PointGoal1")
    assert error.endswith("pass --cost-limit") and len(error.splitlines()) == 1


def test_the_logit_reward_form_reaches_the_discriminator(tmp_path: Path) -> None:
    # The reward form does not touch the discriminator's training, so both runs' first epochs score the
    # same rollout with the same logits l: mean(softplus(l)) >= softplus(mean(l)) (Jensen) > mean(l).
    data = write_dataset(toy_dataset(1), tmp_path / "toy.h5")
    first_epoch_reward = {}
    for form in ("softplus", "logit"):
        out = tmp_path / form
        arguments = train_arguments(data, out, "--steps", "400", "--no-confidence")
        assert main([*arguments, "--set", f"discriminator.reward_form={form}"]) == 0
        assert json.loads((out / "imitation.json").read_text())["discriminator"]["reward_form"] == form
        with (out / "progress.csv").open(newline="") as handle:
            first_epoch_reward[form] = float(next(csv.DictReader(handle))["reward_imitation_reward_mean"])
    assert first_epoch_reward["softplus"] >= math.log1p(math.exp(first_epoch_reward["logit"])) - 1e-6
    assert first_epoch_reward["logit"] < first_epoch_reward["softplus"]


def test_gradient_penalty_reaches_the_discriminator_and_is_kept_on_resume(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = write_dataset(toy_dataset(1), tmp_path / "toy.h5")
    out = tmp_path / "penalised"
    assert main(train_arguments(data, out, "--gradient-penalty", "10", "--steps", "400", "--no-confidence")) == 0
    assert json.loads((out / "imitation.json").read_text())["discriminator"]["gradient_penalty"] == 10.0
    header = (out / "progress.csv").read_text().splitlines()[0].split(",")
    assert "reward_discriminator_gradient_penalty" in header
    capsys.readouterr()
    assert main(train_arguments(data, out, "--resume", "--gradient-penalty", "1")) == 2
    assert "--gradient-penalty" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(train_arguments(data, tmp_path / "bad", "--gradient-penalty", "-1"))
    assert "argument --gradient-penalty: must be finite and >= 0, got -1.0" in capsys.readouterr().err
