"""A done dataset that this machine lacks is built again for the jobs that need it, and its committed
record is never replaced: identical or not, the record stays, and the sweep says which (docs/sweep.md)."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from safeil.data.format import read_content_checksum, read_dataset
from safeil.sweep.campaign import parse_campaign
from safeil.sweep.commands import DATASET_FILE, DATASET_RECORD_FILE, JOB_FILE
from safeil.sweep.jobs import Roots
from safeil.sweep.records import rebuilt_dataset_note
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
    done = run_job(episodes, roots, campaign.jobs, deadline)
    assert done["status"] == COMPLETED
    record = roots.record(episodes)
    built = json.loads((record / DATASET_RECORD_FILE).read_text())["sha256"]

    def rebuild() -> dict:
        (roots.run(episodes) / DATASET_FILE).unlink()  # a fresh clone: the record without the dataset
        before = {path.name: path.read_bytes() for path in record.iterdir()}
        outcome = run_job(episodes, roots, campaign.jobs, deadline)
        assert outcome["status"] == COMPLETED and (roots.run(episodes) / DATASET_FILE).is_file()
        assert {path.name: path.read_bytes() for path in record.iterdir()} == before
        return outcome

    assert rebuild()["reason"] == "rebuilt, identical to its record"
    summary = json.loads((record / DATASET_RECORD_FILE).read_text())
    assert summary["content_sha256"] == read_content_checksum(roots.run(episodes) / DATASET_FILE)
    # Each array's digest runs over its trajectories in order (docs/data_format.md, "Checksums").
    trajectories = read_dataset(roots.run(episodes) / DATASET_FILE).trajectories
    observations = hashlib.sha256()
    for trajectory in trajectories:
        array = np.ascontiguousarray(trajectory.observations, dtype=trajectory.observations.dtype.newbyteorder("<"))
        shape = ",".join(str(size) for size in array.shape)
        observations.update(f"observations\0{array.dtype.str}\0[{shape}]\0".encode() + array.tobytes())
    assert summary["array_sha256"]["observations"] == observations.hexdigest()
    assert set(summary["array_sha256"]) == {"observations", "actions", "rewards", "costs", "terminations",
                                            "truncations"}  # fmt: skip

    # As on a fresh clone: the expert's run is gone and the build reads its record's slim policy. The
    # trajectories are the same; the file is not, since its metadata names where the expert was read from.
    shutil.rmtree(roots.run(expert))
    reason = rebuild()["reason"]
    rebuilt = roots.run(episodes) / DATASET_FILE
    assert hashlib.sha256(rebuilt.read_bytes()).hexdigest() != built
    assert reason.startswith("rebuilt with the same trajectories as its record") and built[:12] in reason
    assert read_content_checksum(rebuilt) == summary["content_sha256"]

    # As on another processor, whose rounding gives other episodes: the record made elsewhere is kept.
    other_episodes = [{**row, "episode_return": row["episode_return"] + 1.0} for row in summary["trajectories"]]
    (record / DATASET_RECORD_FILE).write_text(
        json.dumps({**summary, "content_sha256": "0" * 64, "trajectories": other_episodes})
    )
    job = json.loads((record / JOB_FILE).read_text())
    reason = rebuild()["reason"]
    assert reason.startswith("rebuilt on this machine with other trajectories") and built[:12] in reason
    assert "record is kept" in reason
    assert json.loads((record / JOB_FILE).read_text()) == job

    # The other verdicts compare the same rebuilt file with other records, so they need no rebuild.
    def verdict(dataset_record: dict) -> str:
        (record / DATASET_RECORD_FILE).write_text(json.dumps(dataset_record))
        return rebuilt_dataset_note(episodes, roots)

    # The same episodes (seed, return and cost) in other array bytes, as from another machine.
    arrays = {**summary["array_sha256"], "actions": "0" * 64}
    reason = verdict({**summary, "content_sha256": "0" * 64, "array_sha256": arrays})
    assert reason.startswith("rebuilt with the same seed, return and cost in every trajectory as its record, but")
    assert "other bytes in its actions (" in reason and "its record's 000000000000" in reason, reason
    assert "record is kept" in reason
    unnamed = {key: value for key, value in summary.items() if key != "array_sha256"}  # a record without them
    assert "other bytes in its arrays (" in verdict({**unnamed, "content_sha256": "0" * 64})
    # Every array agrees: the rest of the content digest (space bounds, environment id) differs.
    assert "other bytes in its space bounds or environment id (" in verdict({**summary, "content_sha256": "0" * 64})
    # A record without a content digest is compared by each trajectory's seed, return and cost.
    older = {key: value for key, value in summary.items() if key != "content_sha256"}
    reason = verdict(older)
    assert reason.startswith("rebuilt with the same seed, return and cost in every trajectory") and "but" not in reason
    assert verdict({**older, "trajectories": other_episodes}).startswith("rebuilt on this machine with other")


def test_a_training_record_names_the_content_of_the_data_it_read(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    document = {
        **DOCUMENT,
        "grids": {
            **DOCUMENT["grids"],
            "imitation": {
                "command": "train",
                "matrix": {"task": ["toy"], "algo": ["gail"], "seed": [0]},
                "options": {
                    "steps": 200,
                    "num_envs": 2,
                    "steps_per_epoch": 100,
                    "bc_epochs": 1,
                    "no_tensorboard": True,
                },
                "inputs": {"data": "episodes"},
            },
        },
    }
    campaign = parse_campaign(document, tmp_path / "toy.toml")
    roots = Roots(tmp_path / "runs", tmp_path / "records")
    deadline = Deadline(at=None, stop_file=tmp_path / "stop")
    outcomes: list[dict] = []
    for job in campaign.jobs:
        outcomes.append(run_job(job, roots, campaign.jobs, deadline))
        assert outcomes[-1]["status"] == COMPLETED, outcomes[-1]
    dataset = roots.run(campaign.jobs[1]) / DATASET_FILE
    job = json.loads((roots.record(campaign.jobs[2]) / JOB_FILE).read_text())
    relative = f"{campaign.jobs[1].directory}/{DATASET_FILE}"
    assert job["input_datasets"] == {relative: hashlib.sha256(dataset.read_bytes()).hexdigest()}
    assert job["input_dataset_contents"] == {relative: read_content_checksum(dataset)}
