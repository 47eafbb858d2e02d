"""The fidelity benchmark's statistics and bookkeeping (benchmarks/fidelity.py), against hand-computed
values; and its quick mode against the reference, where a reference environment is available."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))
import fidelity  # noqa: E402
import reference_worker  # noqa: E402


def test_compare_hand_computed():
    # means 2 and 4; sample variances 1 and 4; SE of the difference sqrt(1/3 + 4/3) = 1.2910.
    result = fidelity.compare(np.array([1.0, 2.0, 3.0]), np.array([2.0, 4.0, 6.0]))
    assert result["safeil"] == 2.0 and result["reference"] == 4.0
    assert result["z"] == pytest.approx(-2.0 / np.sqrt(5.0 / 3.0))
    assert result["agree"] is True  # |z| = 1.55 < 2
    far = fidelity.compare(np.array([1.0, 1.1, 0.9]), np.array([2.0, 2.1, 1.9]))
    assert far["agree"] is False  # z = -12.2, and 50% apart
    # Within 5% of the reference's mean agrees even when the errors are tiny.
    assert fidelity.compare(np.array([100.0, 100.0]), np.array([104.0, 104.0]))["agree"] is True
    assert fidelity.compare(np.zeros(4), np.zeros(4)) == pytest.approx(
        {"safeil": 0.0, "safeil_se": 0.0, "reference": 0.0, "reference_se": 0.0, "z": 0.0, "agree": True}
    )


def test_parting_steps_and_path_metrics():
    steps = np.arange(6, dtype=float)
    ours = np.stack([np.column_stack([steps, np.zeros(6)])] * 2)
    theirs = ours.copy()
    theirs[0, 3:, 1] += 1e-3  # parts at step 3
    theirs[1, :, 0] += 1e-9  # never further apart than 1e-6
    assert fidelity.parting_steps(ours, theirs) == [3, 5]
    displacement, length = fidelity.path_metrics(np.array([[[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]]]))
    assert displacement[0] == pytest.approx(5.0) and length[0] == pytest.approx(7.0)


def test_open_loop_sequence_is_the_documented_formula():
    action = reference_worker.open_loop_action("open-loop-1", 7, 3)
    k = np.arange(3)
    np.testing.assert_allclose(action, np.clip(0.8 * np.sin(0.05 * 7 * (1 + 0.3 * k) + k) + 0.2, -1, 1))


def test_goal_seeker_turns_towards_the_goal_bin():
    observation = np.zeros(40)
    observation[12 + 4] = 0.9  # bin 4 of 16: 101.25 degrees to the left of the lidar's +x axis
    thrust, turn = reference_worker.goal_seeking_action(observation, "Point", 12)
    assert thrust == 0.0 and turn == 1.0
    observation[12 + 4], observation[12 + 0] = 0.0, 0.9  # bin 0: 11.25 degrees left, straight ahead
    thrust, turn = reference_worker.goal_seeking_action(observation, "Point", 12)
    assert thrust == 1.0 and turn == pytest.approx(2 * np.pi / 16)


def test_write_document_keeps_the_prose(tmp_path):
    document = tmp_path / "fidelity.md"
    document.write_text(f"# Title\n\nprose\n\n{fidelity.MARKER_BEGIN}\nold\n{fidelity.MARKER_END}\n\nmore prose\n")
    fidelity.write_document(document, "new table\n")
    assert document.read_text() == (
        f"# Title\n\nprose\n\n{fidelity.MARKER_BEGIN}\nnew table\n{fidelity.MARKER_END}\n\nmore prose\n"
    )
    (tmp_path / "bare.md").write_text("no markers\n")
    with pytest.raises(ValueError, match="markers"):
        fidelity.write_document(tmp_path / "bare.md", "x")


def test_max_steps_ends_every_episode_after_that_many_steps_on_both_sides():
    job = fidelity.Job("PointGoal1", "open-loop-1", "open-loop-1", (0, 1), max_steps=7)
    _, paths = fidelity.safeil_episodes(job)
    assert paths.shape == (2, 8, 2)  # the start and 7 steps, per seed
    arguments = ["episodes", "--env", "SafetyPointGoal1-v0", "--policy", "open-loop-1", "--seeds", "0"]
    parsed = reference_worker.build_parser().parse_args([*arguments, "--out", "x.npy", "--max-steps", "7"])
    assert parsed.max_steps == 7


REFERENCE_PYTHON = os.environ.get("SAFEIL_REFERENCE_PYTHON")


@pytest.mark.slow
@pytest.mark.skipif(
    not REFERENCE_PYTHON,
    reason="no reference Safety-Gymnasium: set SAFEIL_REFERENCE_PYTHON to its Python 3.10 (.ci/run builds one "
    "where pyenv has 3.10) to run the fidelity benchmark's quick mode",
)
def test_fidelity_quick_mode_runs_against_the_reference():
    """Every task, one seed, open-loop-1's first 50 steps: no reset differs (exit 0). One layout per task is
    enough to catch a reset that differs; the statistical comparison is the benchmark's full mode
    (docs/fidelity.md)."""
    command = [sys.executable, str(BENCHMARKS / "fidelity.py"), "--quick", "--episodes", "1", "--max-steps", "50"]
    completed = subprocess.run(
        [*command, "--reference-python", str(REFERENCE_PYTHON)],
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert completed.returncode == 0, completed.stdout[-2000:] + completed.stderr[-2000:]
    assert "Means outside tolerance" in completed.stdout


def _toy_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="toy")
    sub = parser.add_subparsers(dest="cmd", required=True)
    double = sub.add_parser("double")
    double.add_argument("--value", type=int, required=True)
    double.set_defaults(func=lambda args: {"doubled": 2 * args.value})
    fail = sub.add_parser("fail")
    fail.set_defaults(func=lambda args: 1 / 0)
    return parser


def test_serve_answers_each_line_and_survives_the_failing_ones(capsys):
    lines = [
        '["double", "--value", "21"]',
        "not json",
        '["fail"]',
        "",
        '["serve"]',
        '["double"]',
        '["double", "--value", "2"]',
    ]
    assert reference_worker.serve(lines, _toy_parser()) == 0
    answers = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert answers[0] == {"doubled": 42} and answers[-1] == {"doubled": 4}
    assert len(answers) == 6  # the blank line gets no answer
    assert answers[2]["error"].startswith("ZeroDivisionError")
    assert all("error" in answer for answer in answers[1:5])


def test_a_pool_names_the_failing_job_and_goes_on_serving():
    from reference_pool import ReferencePool, ReferenceWorkerError

    # Under this Python the worker starts (it imports the reference only when a subcommand needs it), so
    # the pool's plumbing is checked without the reference: bad arguments fail in the worker, by name.
    with ReferencePool(sys.executable, 1) as pool:
        for _ in range(2):
            with pytest.raises(ReferenceWorkerError, match=r"failed on \['episodes', '--env'"):
                pool.run(["episodes", "--env", "SafetyPointGoal1-v0"])
