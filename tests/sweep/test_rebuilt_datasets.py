"""A done dataset that this machine lacks is built again for the jobs that need it, and its committed
record is never replaced: identical or not, the record stays, and the sweep says which (docs/sweep.md)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from safeil.sweep.campaign import parse_campaign
from safeil.sweep.commands import DATASET_FILE, DATASET_RECORD_FILE, JOB_FILE
from safeil.sweep.jobs import Roots
from safeil.sweep.worker import COMPLETED, Deadline, run_job

DOCUMENT = {
    "campaign": {"runs": "runs", "records": "records"},
    "tasks": {"toy": {"cost_limit": 1}},
    "grids": {
        "experts": {
            "command": "expert train",
            "matrix": {"task": ["toy"], "seed": [0]},
            "options": {"steps": 200, "num_envs": 2, "steps_per_epoch": 100, "hidden_sizes": "16,16"},
        },
        "episodes": {
            "command": "data collect",
            "matrix": {"task": ["toy"]},
            "options": {"safe": 2, "unsafe": 0, "label_limit": 1000, "max_episodes": 20},
            "inputs": {"expert": "experts"},
        },
    },
}


def test_a_rebuilt_dataset_never_replaces_its_record(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    campaign = parse_campaign(DOCUMENT, tmp_path / "toy.toml")
    roots = Roots(tmp_path / "runs", tmp_path / "records")
    deadline = Deadline(at=None, stop_file=tmp_path / "stop")
    expert, episodes = campaign.jobs
    assert run_job(expert, roots, campaign.jobs, deadline)["status"] == COMPLETED
    done = run_job(episodes, roots, campaign.jobs, deadline, {"job": expert.directory, "status": COMPLETED})
    assert done["status"] == COMPLETED
    record = roots.record(episodes)
    built = json.loads((record / DATASET_RECORD_FILE).read_text())["sha256"]

    def rebuild() -> dict:
        (roots.run(episodes) / DATASET_FILE).unlink()  # a fresh clone: the record without the dataset
        before = {path.name: path.read_bytes() for path in record.iterdir()}
        outcome = run_job(episodes, roots, campaign.jobs, deadline, {"job": expert.directory, "status": COMPLETED})
        assert outcome["status"] == COMPLETED and (roots.run(episodes) / DATASET_FILE).is_file()
        assert {path.name: path.read_bytes() for path in record.iterdir()} == before
        return outcome

    assert rebuild()["reason"] == "rebuilt, identical to its record"

    # As on another processor, whose rounding gives other episodes: the record made elsewhere is kept.
    summary = json.loads((record / DATASET_RECORD_FILE).read_text())
    (record / DATASET_RECORD_FILE).write_text(json.dumps({**summary, "sha256": "0" * 64}))
    job = json.loads((record / JOB_FILE).read_text())
    reason = rebuild()["reason"]
    assert built[:12] in reason and "0" * 12 in reason and "record is kept" in reason
    assert json.loads((record / JOB_FILE).read_text()) == job
