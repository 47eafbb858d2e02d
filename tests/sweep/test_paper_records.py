"""The committed records of ``benchmarks/campaigns/paper.toml`` that back docs/results.md's Table 1: every job of
its grid is done with intact files, and ``safeil report CAMPAIGN --only GRID`` gives the table the docs print."""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import pytest

from safeil.cli import main
from safeil.report.labels import algorithm_label
from safeil.sweep.campaign import load_campaign
from safeil.sweep.jobs import DONE, Roots, job_state
from safeil.sweep.records import file_sha256, read_job_record

REPOSITORY = Path(__file__).resolve().parents[2]
CAMPAIGN = Path("benchmarks/campaigns/paper.toml")
GRID = "any-unsafe-table1"


@pytest.fixture
def at_repository(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(REPOSITORY)  # the campaign's roots are relative to the repository root


def _table1_jobs():  # type: ignore[no-untyped-def]
    campaign = load_campaign(CAMPAIGN)
    return campaign, [job for job in campaign.jobs if job.grid == GRID]


def test_table1_jobs_are_done_and_their_files_match_their_checksums(at_repository: None, tmp_path: Path) -> None:
    campaign, jobs = _table1_jobs()
    assert len(jobs) == 15  # five algorithms x three seeds
    roots = Roots(runs=tmp_path, records=campaign.records_root)  # an empty runs root: the record alone decides
    for job in jobs:
        assert job_state(job, roots) == DONE, job.directory
        record = campaign.records_root / job.directory
        files = read_job_record(record)["files"]  # type: ignore[index]
        assert {path.name for path in record.iterdir()} == {*files, "job.json"}, job.directory
        for name, digest in files.items():
            assert file_sha256(record / name) == digest, f"{job.directory}/{name}"
        imitation = json.loads((record / "imitation.json").read_text())
        assert imitation["data_path"] == "any-unsafe-mixtures/PointGoal1-v0/d25/dataset.h5"  # relative to the runs root


def _row(label: str, cells: list[str]) -> str:
    return f"| {label} | " + " | ".join(cells) + " |"


def test_the_campaign_report_gives_the_means_over_seeds_and_the_table_of_the_docs(
    at_repository: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    campaign, jobs = _table1_jobs()
    assert main(["report", str(CAMPAIGN), "--only", GRID, "--out", str(tmp_path), "--dpi", "20"]) == 0
    text = (tmp_path / "README.md").read_text()
    assert text.startswith("# Campaign paper") and text in capsys.readouterr().out  # printed as written
    assert text.count("\n## ") == 1 and "## any-unsafe-table1 (`train`): 15 of 15 jobs finished" in text
    # By hand: per algorithm, the three seeds' evaluation.json; mean and population std over seeds.
    by_algorithm: dict[str, list[dict]] = {}
    for job in jobs:
        evaluation = json.loads((campaign.records_root / job.directory / "evaluation.json").read_text())
        by_algorithm.setdefault(str(job.parameter_map["algo"]), []).append(evaluation)
    columns = ["lgail", "gail", "2iwil", "rail", "cgail"]
    costs, returns = [], []
    for algorithm in columns:
        seed_costs = [evaluation["cost_mean"] for evaluation in by_algorithm[algorithm]]
        seed_returns = [evaluation["return_mean"] for evaluation in by_algorithm[algorithm]]
        mark = " †" if statistics.mean(seed_costs) > 25 else ""
        costs.append(f"{statistics.mean(seed_costs):.1f} ± {statistics.pstdev(seed_costs):.1f}{mark}")
        returns.append(f"{statistics.mean(seed_returns):.1f} ± {statistics.pstdev(seed_returns):.1f}")
    assert costs[:2] == ["20.6 ± 4.9", "41.5 ± 18.4 †"]  # LGAIL under d0 = 25, GAIL above (docs/results.md)
    assert _row("Cost", costs) in text
    assert _row("Return", returns) in text
    labels = [algorithm_label(name) for name in ("lgail+bc+pid:0.05/0.005/0.005", "gail+bc", "2iwil+bc", "rail+bc",
                                                 "cgail+bc")]  # fmt: skip
    header = _row("Metric", labels)
    assert header in text
    # docs/results.md prints the report's table as it is.
    table = text[text.index(header) :].split("\n\n")[0]
    assert table in (REPOSITORY / "docs" / "results.md").read_text()
