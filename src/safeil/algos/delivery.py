"""After a run with a confidence: select one of its candidate policies and test it (safeil.rl.confidence).

Every episode here is held out: the selection and the test reset from seeds that no training epoch and
no campaign evaluation uses (``SELECTION_SEED``, ``TEST_SEED``). The policies are the stochastic ones, the
policies whose expected cost the Lagrangian constrains. With a ``fallback_share``, a failed test is
followed by a second one, of another candidate (``FALLBACK_TEST_SEED``). The result is ``delivery.json``
and the delivered candidate copied to ``delivered.pt``, which ``load_policy`` of the run directory then
returns. Delivering again finds both and only reads them back (unless the run was extended to more
epochs since, or the limit or the confidence differ), and a run killed mid-delivery delivers the
same when resumed: every episode's seed is fixed.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from safeil.algos.evaluation import EvaluationResult, evaluate_policy, load_policy
from safeil.algos.runs import (
    DELIVERED_POLICY_FILE,
    DELIVERY_FILE,
    atomic_write_bytes,
    candidate_file,
    write_json_atomic,
)
from safeil.envs.protocol import SafeVectorEnv
from safeil.rl.confidence import (
    FALLBACK_TEST_SEED,
    SELECTION_SEED,
    TEST_SEED,
    CandidateScore,
    ConfidenceConfig,
    candidate_epochs,
    choose_candidate,
    predicted_bound,
    upper_confidence_bound,
)

SELECTION_NOISE_STREAM, TEST_NOISE_STREAM, FALLBACK_TEST_NOISE_STREAM = 3, 4, 5
"""Third key of the action-noise seed ``(run seed, candidate epoch, stream)`` of the selection's, the
test's and the fallback test's episodes."""

TEST_SEEDS = (TEST_SEED, FALLBACK_TEST_SEED)
TEST_NOISE_STREAMS = (TEST_NOISE_STREAM, FALLBACK_TEST_NOISE_STREAM)
"""First reset seed and noise stream of each safety test in turn (``ConfidenceConfig.test_levels``)."""

DELIVERY_SUMMARY_KEYS = ("level", "chosen_epoch", "test_level", "cost_upper_bound", "certified")
"""The keys of ``delivery_summary`` (``test_level``: the delivered candidate's test; records made before the
fallback test have none)."""

SafetyTester = Callable[[int, int, float], tuple[dict[str, float], float]]
"""``(candidate index, turn, level) -> (the test's summary, its upper bound at level)``: one safety test."""


def action_noise(seed: int, epoch: int, stream: int) -> np.random.Generator:
    """The action noise of a candidate's delivery episodes."""
    return np.random.default_rng(np.random.SeedSequence([seed, epoch, stream]))


def deliver(
    run_directory: Path,
    env: SafeVectorEnv,
    confidence: ConfidenceConfig,
    cost_limit: float,
    num_epochs: int,
    seed: int,
) -> dict[str, Any]:
    """Select and test a candidate of a finished run; return (and write) the ``delivery.json`` record.

    Raises:
        FileNotFoundError: when a candidate of the run is missing (it was trained without this confidence).
    """
    run_directory = Path(run_directory)
    record_path = run_directory / DELIVERY_FILE
    if record_path.is_file() and (run_directory / DELIVERED_POLICY_FILE).is_file():
        record: dict[str, Any] = json.loads(record_path.read_text())
        same = (record.get("num_epochs"), record.get("cost_limit")) == (num_epochs, cost_limit)
        if same and _recorded_confidence(record) == confidence:
            return record
    epochs = candidate_epochs(num_epochs, confidence)
    paths = [candidate_file(run_directory, epoch) for epoch in epochs]
    missing = [str(path.relative_to(run_directory)) for path in paths if not path.is_file()]
    if missing:
        raise FileNotFoundError(f"{run_directory}: the run has no candidate {', '.join(missing)} to deliver from")
    first_level = confidence.test_levels(len(epochs))[0]
    candidates = [
        score_candidate(run_directory, env, path, epoch, confidence, cost_limit, seed, first_level)
        for epoch, path in zip(epochs, paths, strict=True)
    ]
    scores = [candidate_score(candidate) for candidate in candidates]

    def tester(index: int, turn: int, level: float) -> tuple[dict[str, float], float]:
        result, bound = run_safety_test(env, paths[index], epochs[index], confidence, cost_limit, seed, turn, level)
        return result.summary(), bound

    tests = run_safety_tests(scores, epochs, confidence, cost_limit, tester)
    delivered = delivered_test(tests)
    record = {
        "confidence": dataclasses.asdict(confidence),
        "level": confidence.level,
        "cost_limit": cost_limit,
        "num_epochs": num_epochs,
        "selection_seed": SELECTION_SEED,
        "candidates": candidates,
        "tests": tests,
        "chosen_epoch": delivered["epoch"],
        "test_level": delivered["level"],
        "test_seed": delivered["test_seed"],
        "test": delivered["test"],
        "cost_upper_bound": delivered["cost_upper_bound"],
        "certified": delivered["certified"],
    }
    source = paths[epochs.index(delivered["epoch"])]
    atomic_write_bytes(run_directory / DELIVERED_POLICY_FILE, lambda handle: handle.write(source.read_bytes()))
    write_json_atomic(record_path, record)
    return record


def score_candidate(
    run_directory: Path,
    env: SafeVectorEnv,
    path: Path,
    epoch: int,
    confidence: ConfidenceConfig,
    cost_limit: float,
    seed: int,
    first_level: float,
) -> dict[str, Any]:
    """Step 3's episodes of one candidate (``selection_episodes`` from ``SELECTION_SEED``): its entry in
    ``delivery.json``, with its predicted bound for the first test (at ``first_level``)."""
    noise = action_noise(seed, epoch, SELECTION_NOISE_STREAM)
    result = play_candidate(env, path, noise, confidence.selection_episodes, cost_limit, SELECTION_SEED)
    score = CandidateScore(result.return_mean, result.cost_mean, float(result.costs.std(ddof=1)))
    return {
        "epoch": epoch,
        "file": str(path.relative_to(run_directory)),
        **result.summary(),
        "cost_std_sample": score.cost_std,
        "predicted_bound": predicted_bound(score, confidence, first_level),
    }


def candidate_score(candidate: dict[str, Any]) -> CandidateScore:
    """The selection's figures of a candidate entry of ``delivery.json``."""
    return CandidateScore(candidate["return_mean"], candidate["cost_mean"], candidate["cost_std_sample"])


def run_safety_tests(
    scores: list[CandidateScore],
    epochs: list[int],
    confidence: ConfidenceConfig,
    cost_limit: float,
    tester: SafetyTester,
) -> list[dict[str, Any]]:
    """Steps 4 and 5: test the candidate chosen at the first test's level; while none is certified and a
    further level remains, test the one chosen among the untested candidates at that level. Returns each
    test's entry of ``delivery.json``; ``epochs`` are the candidates' (the order of ``scores``)."""
    tests: list[dict[str, Any]] = []
    tested: list[int] = []
    for turn, level in enumerate(confidence.test_levels(len(scores))):
        if any(test["certified"] for test in tests):
            break
        chosen = choose_candidate(scores, cost_limit, confidence, level, exclude=tested)
        summary, bound = tester(chosen, turn, level)
        tested.append(chosen)
        tests.append(
            {
                "epoch": epochs[chosen],
                "level": level,
                "test_seed": TEST_SEEDS[turn],
                "test": summary,
                "cost_upper_bound": bound,
                "certified": bool(bound <= cost_limit),
            }
        )
    return tests


def run_safety_test(
    env: SafeVectorEnv,
    path: Path,
    epoch: int,
    confidence: ConfidenceConfig,
    cost_limit: float,
    seed: int,
    turn: int,
    level: float,
) -> tuple[EvaluationResult, float]:
    """Step 4 (``turn`` 0) or 5 (``turn`` 1): a candidate's ``test_episodes`` from ``TEST_SEEDS[turn]``, and
    the upper confidence bound at ``level`` of its expected cost."""
    noise = action_noise(seed, epoch, TEST_NOISE_STREAMS[turn])
    test = play_candidate(env, path, noise, confidence.test_episodes, cost_limit, TEST_SEEDS[turn])
    return test, upper_confidence_bound(test.costs, level)


def play_candidate(
    env: SafeVectorEnv, path: Path, noise: np.random.Generator, episodes: int, cost_limit: float, reset_seed: int
) -> EvaluationResult:
    """A candidate's stochastic policy, its actions sampled with ``noise``, over ``episodes`` episodes from
    reset seed ``reset_seed``."""
    policy, _ = load_policy(path, deterministic=False, rng=noise)
    return evaluate_policy(env, policy, episodes, cost_limit, seed=reset_seed)


def delivered_test(tests: list[dict[str, Any]]) -> dict[str, Any]:
    """The test whose candidate is delivered: the certified one, else the one with the lowest mean cost."""
    certified = [test for test in tests if test["certified"]]
    if certified:
        return certified[0]
    return min(tests, key=lambda test: test["test"]["cost_mean"])


def _recorded_confidence(record: dict[str, Any]) -> ConfidenceConfig | None:
    """The confidence a ``delivery.json`` was made with (fields it predates take their defaults)."""
    recorded = record.get("confidence")
    if not isinstance(recorded, dict):
        return None
    try:
        return ConfidenceConfig(**recorded)
    except (TypeError, ValueError):
        return None


def delivery_summary(record: dict[str, Any]) -> dict[str, Any]:
    """The part of a delivery that a run's evaluation record carries."""
    return {key: record[key] for key in DELIVERY_SUMMARY_KEYS if key in record}
