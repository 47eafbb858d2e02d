"""A run with a confidence keeps candidates, selects and tests one on held-out episodes, and delivers it:
the run's policy from then on. Checked against evaluations recomputed here, on the toy task."""

from __future__ import annotations

import csv
import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from safeil.algos.delivery import FALLBACK_TEST_NOISE_STREAM, TEST_NOISE_STREAM, deliver, run_safety_tests
from safeil.algos.evaluation import evaluate_policy, load_policy
from safeil.algos.imitation import make_imitation_config, train_imitation
from safeil.algos.runs import DELIVERED_POLICY_FILE, DELIVERY_FILE
from safeil.data.format import write_dataset
from safeil.envs.toy_expert import toy_dataset, toy_env
from safeil.rl.confidence import (
    FALLBACK_TEST_SEED,
    TEST_SEED,
    CandidateScore,
    ConfidenceConfig,
    upper_confidence_bound,
)

CONFIDENCE = ConfidenceConfig(level=0.9, test_episodes=8, candidates=2, candidate_window=1.0, selection_episodes=4)


def config_for(path: Path, **overrides):  # type: ignore[no-untyped-def]
    settings = {
        "env_id": "toy",
        "cost_limit": 2.0,
        "num_envs": 4,
        "steps_per_epoch": 400,
        "total_steps": 2000,
        "evaluation_episodes": 8,
        "seed": 5,
        "confidence": CONFIDENCE,
        **overrides,
    }
    return make_imitation_config("lgail", path, **settings)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_dataset(toy_dataset(4), tmp_path_factory.mktemp("data") / "toy.h5")


@pytest.fixture(scope="module")
def finished_run(dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished run of ``config_for(dataset)``, delivered; tests that change it work on a copy."""
    run = tmp_path_factory.mktemp("finished") / "run"
    train_imitation(config_for(dataset), run, env=toy_env(4), tensorboard=False)
    return run


def copy_of(run: Path, tmp_path: Path) -> Path:
    shutil.copytree(run, tmp_path / "run")
    return tmp_path / "run"


def test_the_delivered_policy_is_the_chosen_candidate_and_its_test_is_what_it_says(
    dataset: Path, tmp_path: Path
) -> None:
    run = tmp_path / "run"
    record = train_imitation(config_for(dataset), run, env=toy_env(4), tensorboard=False)
    delivery = json.loads((run / DELIVERY_FILE).read_text())
    assert [candidate["epoch"] for candidate in delivery["candidates"]] == [3, 5]  # 5 epochs, window 1, 2 kept
    chosen = delivery["chosen_epoch"]
    assert (run / DELIVERED_POLICY_FILE).read_bytes() == (run / "candidates" / f"epoch-{chosen:06d}.pt").read_bytes()
    assert load_policy(run)[1].epoch == chosen  # the run's policy is the delivered one
    assert record["delivery"] == {
        key: delivery[key] for key in ("level", "chosen_epoch", "test_level", "cost_upper_bound", "certified")
    }
    assert len(delivery["tests"]) == 1 and delivery["test_level"] == 0.9  # no fallback share: one test

    # The safety test, recomputed: the chosen candidate's stochastic policy on the test's seeds and noise.
    noise = np.random.default_rng(np.random.SeedSequence([5, chosen, TEST_NOISE_STREAM]))
    policy, _ = load_policy(run / "candidates" / f"epoch-{chosen:06d}.pt", deterministic=False, rng=noise)
    test = evaluate_policy(toy_env(4), policy, 8, 2.0, seed=TEST_SEED)
    assert delivery["test"]["cost_mean"] == pytest.approx(test.cost_mean)
    assert delivery["cost_upper_bound"] == pytest.approx(upper_confidence_bound(test.costs, 0.9))
    assert delivery["certified"] == (delivery["cost_upper_bound"] <= 2.0)

    with (run / "progress.csv").open() as handle:
        targets = [float(row["cost_target"]) for row in csv.DictReader(handle)]
    assert len(targets) == 5 and all(0.0 <= target <= 2.0 for target in targets)
    assert min(targets) < 2.0  # aimed under d0 once episode costs vary

    again = train_imitation(config_for(dataset), run, resume=True, env=toy_env(4), tensorboard=False)
    assert again == record  # a finished run delivers and evaluates the same again


def replayed_test(run: Path, epoch: int, stream: int, seed: int, cost_limit: float):  # type: ignore[no-untyped-def]
    """A candidate's safety test played here: its stochastic policy on ``seed``'s episodes and ``stream``'s noise."""
    noise = np.random.default_rng(np.random.SeedSequence([5, epoch, stream]))
    policy, _ = load_policy(run / "candidates" / f"epoch-{epoch:06d}.pt", deterministic=False, rng=noise)
    return evaluate_policy(toy_env(4), policy, 8, cost_limit, seed=seed)


def test_a_failed_test_is_followed_by_one_of_another_candidate_at_the_rest_of_the_level(
    finished_run: Path, tmp_path: Path
) -> None:
    # The share decides only the delivery: the run trained with one test has the candidates it needs.
    fallback = dataclasses.replace(CONFIDENCE, fallback_share=0.25)
    run = copy_of(finished_run, tmp_path)
    # At d0 = 0 a test fails once one of its episodes costs anything: both candidates are tested.
    delivery = deliver(run, toy_env(4), fallback, 0.0, 5, 5)
    first, second = delivery["tests"]
    assert {first["epoch"], second["epoch"]} == {3, 5}
    assert (first["level"], second["level"]) == (pytest.approx(0.925), pytest.approx(0.975))
    for entry, stream, seed in (
        (first, TEST_NOISE_STREAM, TEST_SEED),
        (second, FALLBACK_TEST_NOISE_STREAM, FALLBACK_TEST_SEED),
    ):
        test = replayed_test(run, entry["epoch"], stream, seed, 0.0)
        assert test.cost_mean > 0.0 and entry["test_seed"] == seed
        assert entry["test"]["cost_mean"] == pytest.approx(test.cost_mean)
        assert entry["cost_upper_bound"] == pytest.approx(upper_confidence_bound(test.costs, entry["level"]))
        assert entry["certified"] is False
    # Neither certified: the delivered candidate is the one whose test cost less.
    cheaper = min((first, second), key=lambda entry: entry["test"]["cost_mean"])
    assert delivery["chosen_epoch"] == cheaper["epoch"] and delivery["test"] == cheaper["test"]
    assert (delivery["certified"], delivery["test_level"]) == (False, cheaper["level"])
    assert (run / DELIVERED_POLICY_FILE).read_bytes() == (
        run / "candidates" / f"epoch-{cheaper['epoch']:06d}.pt"
    ).read_bytes()


def test_two_tests_of_policies_at_the_limit_certify_one_no_more_often_than_one_minus_the_level() -> None:
    """The worst case for the guarantee: every candidate's expected cost is exactly d0, so a certificate is
    always wrong. The first and the fallback test together give one with probability 0.09 + 0.91 * 0.01 =
    0.0991 <= 0.1; testing the fallback at the level itself would give 0.19. Each simulated delivery goes
    through the tests' loop, its episode costs drawn normal around d0 (std 40, 100 episodes)."""
    config = ConfidenceConfig(level=0.9, test_episodes=100, fallback_share=0.1)
    rng = np.random.default_rng(3)
    limit, trials = 25.0, 6000
    scores = [CandidateScore(10.0, 20.0, 30.0), CandidateScore(12.0, 21.0, 30.0)]

    def at_the_limit(index: int, turn: int, level: float) -> tuple[dict[str, float], float]:
        costs = rng.normal(limit, 40.0, 100)
        return {"cost_mean": float(costs.mean())}, upper_confidence_bound(costs, level)

    deliveries = [run_safety_tests(scores, [1, 2], config, limit, at_the_limit) for _ in range(trials)]
    certified = np.mean([any(test["certified"] for test in tests) for tests in deliveries])
    assert certified == pytest.approx(0.0991, abs=0.012)  # 0.012: about 3 standard errors of 6,000 trials
    second = [tests[1] for tests in deliveries if len(tests) == 2]
    assert len(second) == sum(not tests[0]["certified"] for tests in deliveries)  # a fallback only after a failure
    # Neither candidate is predicted to pass (20 + 2 * 1.34 * 30 / 10 = 28.0 and 29.0 > 25): the first test
    # takes the lower prediction, epoch 1; the fallback the other, at 99%.
    assert {test["epoch"] for test in second} == {2} and all(test["level"] == pytest.approx(0.99) for test in second)
    assert {tests[0]["epoch"] for tests in deliveries} == {1}


def test_a_delivery_is_read_back_for_the_same_limit_and_confidence_only(
    finished_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import safeil.algos.delivery as delivery_module

    run = copy_of(finished_run, tmp_path)
    record = json.loads((run / DELIVERY_FILE).read_text())
    del record["confidence"]["fallback_share"]  # a record made before the field existed
    (run / DELIVERY_FILE).write_text(json.dumps(record))

    def no_episodes(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise AssertionError("delivered again")

    monkeypatch.setattr(delivery_module, "score_candidate", no_episodes)
    assert deliver(run, toy_env(4), CONFIDENCE, 2.0, 5, 5) == record  # its fields default: the same confidence
    with pytest.raises(AssertionError, match="delivered again"):
        deliver(run, toy_env(4), CONFIDENCE, 1.0, 5, 5)
    with pytest.raises(AssertionError, match="delivered again"):
        deliver(run, toy_env(4), ConfidenceConfig(**{**record["confidence"], "fallback_share": 0.1}), 2.0, 5, 5)


def test_an_interrupted_run_delivers_exactly_what_an_uninterrupted_one_does(dataset: Path, tmp_path: Path) -> None:
    whole = train_imitation(config_for(dataset), tmp_path / "whole", env=toy_env(4), tensorboard=False)
    train_imitation(config_for(dataset), tmp_path / "cut", env=toy_env(4), tensorboard=False, max_epochs=4)
    assert not (tmp_path / "cut" / DELIVERY_FILE).exists()
    resumed = train_imitation(config_for(dataset), tmp_path / "cut", resume=True, env=toy_env(4), tensorboard=False)
    assert resumed == whole
    assert (tmp_path / "cut" / DELIVERY_FILE).read_text() == (tmp_path / "whole" / DELIVERY_FILE).read_text()


def test_a_run_without_its_candidates_cannot_deliver(dataset: Path, tmp_path: Path) -> None:
    train_imitation(config_for(dataset, confidence=None), tmp_path / "plain", env=toy_env(4), tensorboard=False)
    assert not (tmp_path / "plain" / "candidates").exists()
    with pytest.raises(FileNotFoundError, match=r"no candidate candidates/epoch-000003.pt"):
        deliver(tmp_path / "plain", toy_env(4), CONFIDENCE, 2.0, 5, 5)
    assert np.isfinite(json.loads((tmp_path / "plain" / "evaluation.json").read_text())["cost_mean"])


def test_the_delivery_plays_on_one_thread(
    dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, torch_thread_recorder
) -> None:  # type: ignore[no-untyped-def]
    # Torch's CPU kernels round differently with other thread counts, and the tasks' chaotic contacts turn
    # that into other episodes: a delivery must not depend on the process it runs in (docs/confidence.md).
    import safeil.algos.delivery as delivery_module

    real_load = delivery_module.load_policy

    def recording_load(*args, **kwargs):  # type: ignore[no-untyped-def]
        policy, metadata = real_load(*args, **kwargs)
        return torch_thread_recorder.wrap(policy), metadata

    monkeypatch.setattr(delivery_module, "load_policy", recording_load)
    train_imitation(config_for(dataset, total_steps=800), tmp_path / "run", env=toy_env(4), tensorboard=False)
    assert torch_thread_recorder.seen and set(torch_thread_recorder.seen) == {1}
