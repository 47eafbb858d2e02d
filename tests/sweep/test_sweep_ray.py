"""``safeil sweep`` end to end on Ray with a toy grid: kills at random moments, the budget, a 2-node cluster.

Records are compared with those of an uninterrupted sweep of the same grid: every file byte for byte,
except ``progress.csv``'s wall-clock columns and ``job.json``'s ``run`` section (host, node, wall time)
and its checksum of that ``progress.csv``, which differ between any two runs.
"""

from __future__ import annotations

import csv
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

pytest.importorskip("ray")

pytestmark = pytest.mark.xdist_group("ray")  # one Ray test at a time: they share the machine's cores

# Two toy experts (4 epochs of 100 steps each) and an evaluation of each.
TOY_CAMPAIGN = """
[campaign]
runs = "runs"
records = "records"

[tasks.toy]
cost_limit = 1

[grids.experts]
command = "expert train"
matrix = {{ task = ["toy"], seed = [0, 1] }}
options = {{ steps = {steps}, num_envs = 2, steps_per_epoch = 100, hidden_sizes = "16,16", no_tensorboard = true }}

[grids.evaluation]
command = "eval"
matrix = {{ task = ["toy"], seed = [0, 1] }}
options = {{ episodes = 4, seed = 5000, stochastic = true }}
inputs = {{ run = "experts" }}
"""

SWEEP_TIMEOUT = 600  # a guard against a hung sweep, not a figure: a loaded machine takes minutes


def write_campaign(directory: Path, steps: int = 400, extra: str = "") -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "toy.toml"
    path.write_text(TOY_CAMPAIGN.format(steps=steps) + extra)
    return path


def sweep(campaign: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "safeil.cli", "sweep", campaign.name, "--no-progress", *extra],
        cwd=campaign.parent,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def finish(process: subprocess.Popen) -> str:
    output, _ = process.communicate(timeout=SWEEP_TIMEOUT)
    assert process.returncode == 0, output
    return output


def comparable(records: Path) -> dict[str, object]:
    """Every record file, with the fields that differ between identical runs taken out."""
    content: dict[str, object] = {}
    for path in sorted(records.rglob("*")):
        if not path.is_file():
            continue
        name = str(path.relative_to(records))
        if path.name == "job.json":
            job = json.loads(path.read_text())
            job.pop("run")
            job["files"].pop("progress.csv", None)
            content[name] = job
        elif path.name == "progress.csv":
            with path.open(newline="") as handle:
                rows = list(csv.DictReader(handle))
            content[name] = [{key: value for key, value in row.items() if not _timing(key)} for row in rows]
        else:
            content[name] = path.read_bytes()
    return content


def _timing(column: str) -> bool:
    return column.startswith("time_") or column == "steps_per_second"


@dataclass(frozen=True)
class Reference:
    """An uninterrupted sweep of the toy campaign: its comparable records, and its wall time on this machine
    (Ray's start and stop and four small jobs), the scale for the tests' time bounds on a loaded machine."""

    records: dict[str, object]
    seconds: float
    campaign: Path


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Reference:
    campaign = write_campaign(tmp_path_factory.mktemp("reference"))
    started = time.time()
    finish(sweep(campaign, "--jobs", "2"))
    seconds = time.time() - started
    records = comparable(campaign.parent / "records")
    assert len([name for name in records if name.endswith("job.json")]) == 4
    return Reference(records, seconds, campaign)


def wait_for(condition, timeout: float = 120.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.time() + timeout
    while not condition():
        assert time.time() < deadline, "timed out"
        time.sleep(0.2)


def no_job_alive(runs: Path) -> bool:
    """No process holds a run lock or a worker marker any more."""
    for name in ("run.lock", ".sweep-running"):
        for path in runs.rglob(name):
            text = path.read_text().split()
            if text and text[0].isdigit():
                try:
                    os.kill(int(text[0]), 0)
                    return False
                except ProcessLookupError:
                    pass
    return True


def test_a_sweep_killed_at_a_random_moment_resumes_to_identical_records(reference: Reference, tmp_path: Path) -> None:
    seed = random.randrange(1_000_000)
    delay = random.Random(seed).uniform(1.0, 12.0)
    print(f"killing the sweep {delay:.1f} s after its start (random seed {seed})")
    campaign = write_campaign(tmp_path)
    process = sweep(campaign, "--jobs", "2")
    time.sleep(delay)
    process.kill()
    process.communicate()
    wait_for(lambda: no_job_alive(campaign.parent / "runs"), timeout=60)
    output = finish(sweep(campaign, "--jobs", "2"))
    assert comparable(campaign.parent / "records") == reference.records, output


def test_a_killed_worker_is_retried_and_its_job_resumed(reference: Reference, tmp_path: Path) -> None:
    campaign = write_campaign(tmp_path)
    runs = campaign.parent / "runs"
    process = sweep(campaign, "--jobs", "2")
    job = runs / "experts" / "toy" / "d1-s0"

    def trained_one_epoch() -> bool:
        try:
            return (job / "checkpoint.pt").exists() and (job / ".sweep-running").exists()
        except OSError:
            return False

    wait_for(trained_one_epoch)
    worker = int((job / ".sweep-running").read_text().split()[0])
    os.kill(worker, signal.SIGKILL)
    output = finish(process)
    assert comparable(campaign.parent / "records") == reference.records, output
    log = (job / "job.log").read_text()
    attempts = [line for line in log.splitlines() if line.startswith("$ safeil expert train")]
    assert len(attempts) == 2 and not attempts[0].endswith("--resume") and attempts[1].endswith("--resume"), log


def test_the_budget_starts_no_job_that_cannot_fit(reference: Reference, tmp_path: Path) -> None:
    # The reference's finished toy experts measure the task's speed; a 4,000,000-step job is then many hours long.
    for name in ("runs", "records"):
        shutil.copytree(reference.campaign.parent / name, tmp_path / name)
    campaign = write_campaign(tmp_path, extra="""
[grids.long]
command = "expert train"
matrix = { task = ["toy"], seed = [7] }
options = { steps = 4_000_000, num_envs = 2, steps_per_epoch = 100, hidden_sizes = "16,16", no_tensorboard = true }
""")  # fmt: skip
    started = time.time()
    # --only long: the selection leaves the experts out, and their records still measure the task's speed.
    # A budget of minutes, so that a loaded machine's slow Ray start does not use it up before the decision.
    output = finish(sweep(campaign, "--jobs", "2", "--budget", "10m", "--only", "long"))
    assert "long/toy/d1-s7 not started: expected" in output and "beyond the budget" in output, output
    assert not (campaign.parent / "runs" / "long").exists()
    assert time.time() - started < 600  # it ends once nothing is left to start, not at the budget's end


def test_the_budget_stops_running_jobs_cleanly_by_its_end(reference: Reference, tmp_path: Path) -> None:
    # Long enough that both jobs are usually past their start (imports, Ray's worker). On a machine loaded
    # enough that one is not, it stops at once, files intact, and its log says so in one line: the
    # command's own (tests/faults/test_run_directory.py), or the worker's when the signal came during the
    # imports. The checkpoint after an epoch is checked where one ran, and in
    # test_sigterm_to_the_sweep_stops_its_running_jobs_cleanly, which waits for both.
    campaign = write_campaign(tmp_path, steps=1_000_000)
    started = time.time()
    output = finish(sweep(campaign, "--jobs", "2", "--budget", "40s"))
    elapsed = time.time() - started
    runs = campaign.parent / "runs"
    assert "stopped" in output, output
    for job in ("d1-s0", "d1-s1"):
        log = (runs / "experts" / "toy" / job / "job.log").read_text()
        assert any(f"stopped by SIGTERM {when}" in log for when in ("after epoch", "at once", "while starting")), log
        if "after epoch" in log:
            assert (runs / "experts" / "toy" / job / "checkpoint.pt").exists()
    # Ray's start and stop and one epoch past the deadline: 45 s, or on a loaded machine at most what the
    # uninterrupted sweep took in all.
    assert elapsed < 40 + max(45.0, reference.seconds), (reference.seconds, output)


def test_sigterm_to_the_sweep_stops_its_running_jobs_cleanly(tmp_path: Path) -> None:
    # A cluster scheduler's time limit sends SIGTERM; the sweep then stops as on Ctrl-C (ray.init would
    # otherwise exit at once and leave its jobs unstopped).
    campaign = write_campaign(tmp_path, steps=1_000_000)
    runs = campaign.parent / "runs" / "experts" / "toy"
    process = sweep(campaign, "--jobs", "2", "--only", "experts")
    wait_for(lambda: all((runs / job / "checkpoint.pt").exists() for job in ("d1-s0", "d1-s1")))
    process.send_signal(signal.SIGTERM)
    output = finish(process)
    assert "stopping: running jobs checkpoint and stop" in output and "sweep: 2 stopped" in output, output
    for job in ("d1-s0", "d1-s1"):
        log = (runs / job / "job.log").read_text()
        assert "stopped by SIGTERM after epoch" in log, log


def test_a_two_node_cluster_runs_jobs_on_both_nodes(tmp_path: Path) -> None:
    ray_binary = Path(sys.executable).with_name("ray")
    # Not pytest's deep tmp_path: Ray's socket paths must stay short.
    temporary = Path(tempfile.mkdtemp(prefix="ray"))
    port = str(random.randrange(20_000, 40_000))
    environment = {**os.environ, "RAY_worker_niceness": "0"}
    head = subprocess.Popen([str(ray_binary), "start", "--head", "--port", port, "--num-cpus", "1", "--block",
                             "--include-dashboard", "false", "--temp-dir", str(temporary)],
                            env=environment, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)  # fmt: skip
    nodes = [head]
    try:
        address = f"127.0.0.1:{port}"
        time.sleep(5)
        worker_node = [str(ray_binary), "start", "--address", address, "--num-cpus", "1", "--block"]
        nodes.append(
            subprocess.Popen(worker_node, env=environment, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        )
        campaign = write_campaign(tmp_path, steps=600)
        wait_for(lambda: _node_count(address) == 2, timeout=90)
        finish(sweep(campaign, "--address", address, "--only", "experts"))
        records = campaign.parent / "records" / "experts" / "toy"
        used = {json.loads((records / job / "job.json").read_text())["run"]["node"] for job in ("d1-s0", "d1-s1")}
        assert len(used) == 2
    finally:
        for node in reversed(nodes):
            node.send_signal(signal.SIGTERM)
        for node in reversed(nodes):
            try:
                node.wait(timeout=60)
            except subprocess.TimeoutExpired:
                node.kill()
        shutil.rmtree(temporary, ignore_errors=True)


def _node_count(address: str) -> int:
    script = (
        f"import ray; ray.init(address={address!r}, logging_level='ERROR'); "
        "print(len([node for node in ray.nodes() if node['Alive']]))"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    try:
        return int(result.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        return 0
