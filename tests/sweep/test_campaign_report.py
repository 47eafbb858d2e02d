"""``safeil report CAMPAIGN``: the paper's numbers beside safeil's, and missing jobs listed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from safeil.cli import main
from safeil.commands._paper_tables import held_out_comparison, held_out_without_paper, paper_comparison
from safeil.report.runs import Run


def _run(algorithm: str, cost: float, returns: float, rate: float, within: float, certified: bool | None = None) -> Run:
    evaluation: dict = {"cost_mean": cost, "return_mean": returns, "cost_rate": rate, "fraction_within_limit": within}
    if certified is not None:
        evaluation["delivery"] = {"level": 0.9, "chosen_epoch": 1, "cost_upper_bound": 1.0, "certified": certified}
    return Run(Path("r"), algorithm, "PointGoal1-v0", 25.0, 0, {"env_steps": np.array([1.0])}, evaluation)


def test_the_comparison_puts_the_paper_beside_the_mean_over_seeds() -> None:
    runs = {"lgail+bc": [_run("lgail+bc", 20.0, 12.0, 0.02, 0.6, True), _run("lgail+bc", 30.0, 14.0, 0.04, 0.4, False)],
            "gail": [_run("gail", 41.5, 19.0, 0.05, 0.2)]}  # fmt: skip
    table = paper_comparison("PointGoal1-v0", 25.0, runs)
    assert table is not None
    # LGAIL: Cost (20 + 30) / 2 = 25.0 against the paper's 22.5; Return 13.0 against 10.1; one delivery certified.
    assert "| LGAIL (BC start) | 25.0 | 22.5 | +2.5 | 13.0 | 10.1 | +2.9 | 0.030 | 0.026 | 50% | 1 of 2 |" in table
    assert "| GAIL | 41.5 † | 86.5 | -45.0 | 19.0 | 7.7 | +11.3 | 0.050 | 0.100 | 20% | — |" in table
    assert paper_comparison("PointGoal1-v0", 10.0, runs) is None  # the paper has no such row


def test_the_campaign_report_lists_missing_jobs_and_evaluations(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.chdir(tmp_path)  # a campaign's roots are relative to the working directory
    (tmp_path / "c.toml").write_text(
        '[campaign]\nruns = "runs"\nrecords = "records"\n[tasks.toy]\ncost_limit = 1\n'
        '[grids.experts]\ncommand = "expert train"\nmatrix = { task = ["toy"], seed = [0, 1] }\n'
        '[grids.held-out]\ncommand = "eval"\nmatrix = { task = ["toy"], seed = [0, 1] }\ninputs = { run = "experts" }\n'
        '[grids.imitation]\ncommand = "train"\nmatrix = { task = ["toy"], algo = ["gail"], seed = [0, 1] }\n'
        '[grids.imitation-eval]\ncommand = "eval"\nmatrix = { task = ["toy"], algo = ["gail"], seed = [0, 1] }\n'
        'inputs = { run = "imitation" }\n'
    )
    for grid, name in (("held-out", "s{seed}"), ("imitation-eval", "gail-s{seed}")):
        for seed, cost in ((0, 2.0), (1, 4.0)):
            record = tmp_path / "records" / grid / "toy" / name.format(seed=seed)
            record.mkdir(parents=True)
            (record / "job.json").write_text("{}")
            summary = {"cost_mean": cost, "cost_std": cost / 4, "return_mean": 1.0, "return_std": 0.1,
                       "fraction_within_limit": 0.5, "episodes": 100}  # fmt: skip
            (record / "evaluation.json").write_text(json.dumps(summary))
    assert main(["report", str(tmp_path / "c.toml"), "--out", str(tmp_path / "out")]) == 0
    text = (tmp_path / "out" / "README.md").read_text()
    assert "## experts (`expert train`): 0 of 2 jobs finished" in text
    assert "- `experts/toy/d1-s0`" in text and "- `experts/toy/d1-s1`" in text
    # Table 9's form for evaluated experts: expert k is the grid's k-th seed; the paper has no toy task.
    assert "| toy | expert-1 | 100 | 2.0 ± 0.5 | — | 1.00 ± 0.10 | — |" in text
    assert "| toy | expert-2 | 100 | 4.0 ± 1.0 | — | 1.00 ± 0.10 | — |" in text
    assert "| toy | **mean of 2** | | **3.0** | — | **1.00** | — |" in text
    # Evaluated imitation runs: cost over the two seeds, mean 3.0, population std 1.0.
    assert "| toy | GAIL | 2 | 100 | 3.0 ± 1.0 | 1.00 ± 0.00 | 50% |" in text


def test_a_dataset_grid_is_reported_beside_table_8(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text(
        '[campaign]\nruns = "runs"\nrecords = "records"\n[tasks.PointGoal1-v0]\ncost_limit = 25\n'
        '[grids.experts]\ncommand = "expert train"\nmatrix = { task = ["PointGoal1-v0"], seed = [0] }\n'
        '[grids.mixtures]\ncommand = "data build"\nmatrix = { task = ["PointGoal1-v0"] }\n'
        'inputs = { experts = "experts" }\n'
    )
    record = tmp_path / "records" / "mixtures" / "PointGoal1-v0" / "d25"
    record.mkdir(parents=True)
    (record / "job.json").write_text("{}")
    costs, returns = [0.0, 10.0, 20.0, 60.0, 80.0], [10.0, 12.0, 14.0, 20.0, 24.0]
    rows = [{"episode_cost": c, "episode_return": r} for c, r in zip(costs, returns, strict=True)]
    (record / "dataset.json").write_text(json.dumps({"label_limit": 25.0, "trajectories": rows}))
    assert main(["report", str(tmp_path / "c.toml"), "--out", str(tmp_path / "out")]) == 0
    text = (tmp_path / "out" / "README.md").read_text()
    # By hand: safe {0, 10, 20}: 10.0 ± sqrt(200 / 3) = 8.2, +25% on Table 8's 8.0; unsafe {60, 80}:
    # 70.0 ± 10.0, (70 - 64.9) / 64.9 = +8%; all five: 34.0 ± sqrt(4720 / 5) = 30.7, +26% on 27.0, and
    # their returns 16.0 ± sqrt(136 / 5) = 5.2.
    assert "| PointGoal1-v0 | safe (3) | 10.0 ± 8.2 | 8.0 ± 8.3 | +25% | 12.0 ± 1.6 | 19.5 ± 2.8 |" in text
    assert "| PointGoal1-v0 | unsafe (2) | 70.0 ± 10.0 | 64.9 ± 13.3 | +8% | 22.0 ± 2.0 | 18.9 ± 2.7 |" in text
    assert "| PointGoal1-v0 | mixed (5) | 34.0 ± 30.7 | 27.0 ± 28.7 | +26% | 16.0 ± 5.2 | 19.3 ± 2.8 |" in text


def _write_train_record(
    record: Path, algorithm: str, cost_limit: float, seed: int, cost: float, returns: float,
    env_id: str = "PointGoal1-v0",
) -> None:  # fmt: skip
    """A training record as a sweep commits it: the run's files and a job.json."""
    record.mkdir(parents=True)
    generator = {"algorithm": "trpo-lag", "env_id": env_id, "cost_limit": cost_limit, "seed": seed}
    (record / "imitation.json").write_text(json.dumps({"algorithm": algorithm, "generator": generator}))
    (record / "config.json").write_text(json.dumps(generator))
    (record / "progress.csv").write_text(
        "epoch,env_steps,episode_return,episode_cost,cost_rate\n"
        f"1,1000,{returns},{cost},0.01\n2,2000,{returns},{cost},0.01\n"
    )
    evaluation = {"algorithm": algorithm, "env_id": env_id, "cost_limit": cost_limit, "seed": seed,
                  "episodes": 10, "cost_mean": cost, "cost_std": 0.0, "return_mean": returns, "return_std": 0.0,
                  "cost_rate": 0.01, "fraction_within_limit": 0.5, "finished": True}  # fmt: skip
    (record / "evaluation.json").write_text(json.dumps(evaluation))
    (record / "job.json").write_text("{}")


def test_labelled_and_multi_limit_grids_get_their_own_figures(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from safeil.sweep.campaign import load_campaign

    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text(
        '[campaign]\nruns = "runs"\nrecords = "records"\n[tasks.PointGoal1-v0]\ncost_limit = 25\n'
        '[grids.fig10]\ncommand = "train"\nlabels = ["safe_per_expert"]\n'
        'matrix = { task = ["PointGoal1-v0"], algo = ["gail"], safe_per_expert = [10, 100], seed = [0, 1] }\n'
        '[grids.fig4]\ncommand = "train"\n'
        'matrix = { task = ["PointGoal1-v0"], algo = ["lgail"], cost_limit = [10, 30], seed = [0] }\n'
    )
    campaign = load_campaign(tmp_path / "c.toml")
    for job in campaign.jobs:
        parameters = job.parameter_map
        seed, limit = int(parameters["seed"]), float(parameters["cost_limit"])  # type: ignore[arg-type]
        if job.grid == "fig10":
            size = float(parameters["safe_per_expert"])  # type: ignore[arg-type]
            cost, returns = 40.0 + size / 10 + 2 * seed, 5.0 + seed  # size 10: 41 and 43; size 100: 50 and 52
        else:
            cost, returns = limit - 1.0, 3.0
        _write_train_record(campaign.records_root / job.directory, str(parameters["algo"]), limit, seed, cost, returns)
    assert main(["report", str(tmp_path / "c.toml"), "--out", str(tmp_path / "out")]) == 0
    text = (tmp_path / "out" / "README.md").read_text()
    # Fig. 10: a row per dataset size, mean ± population std over the two seeds, never the sizes pooled.
    assert "| PointGoal1-v0 | GAIL | 10 | 2 | 42.0 ± 1.0 † | 5.50 ± 0.50 | 50% |" in text
    assert "| PointGoal1-v0 | GAIL | 100 | 2 | 51.0 ± 1.0 † | 5.50 ± 0.50 | 50% |" in text
    assert (tmp_path / "out" / "fig10" / "PointGoal1-v0_by_safe_per_expert.png").is_file()
    assert (tmp_path / "out" / "fig10" / "safe_per_expert-10").is_dir()
    assert (tmp_path / "out" / "fig10" / "safe_per_expert-100").is_dir()
    # Fig. 4: one figure with a curve per d0.
    assert list((tmp_path / "out" / "fig4").glob("*_sweep_curves.png"))


def test_only_reports_the_named_grids_and_rejects_an_unknown_one(tmp_path: Path, monkeypatch, capsys) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text(
        '[campaign]\nruns = "runs"\nrecords = "records"\n[tasks.toy]\ncost_limit = 1\n'
        '[grids.experts]\ncommand = "expert train"\nmatrix = { task = ["toy"], seed = [0] }\n'
        '[grids.held-out]\ncommand = "eval"\nmatrix = { task = ["toy"], seed = [0] }\ninputs = { run = "experts" }\n'
    )
    assert main(["report", "c.toml", "--only", "held-out", "--out", "out"]) == 0
    text = (tmp_path / "out" / "README.md").read_text()
    assert "Generated by `safeil report c.toml --only held-out`" in text
    assert "## held-out (`eval`): 0 of 1 jobs finished" in text and "## experts" not in text
    capsys.readouterr()
    assert main(["report", "c.toml", "--only", "table1"]) == 2
    assert "no grid 'table1'; grids: experts, held-out" in capsys.readouterr().err
    assert main(["report", "records", "--only", "held-out"]) == 2  # --only needs a campaign file
    assert "--only held-out: picks grids of a campaign" in capsys.readouterr().err


def test_a_training_grid_reports_its_wall_time_beside_table_6(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from safeil.sweep.campaign import load_campaign

    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text(
        '[campaign]\nruns = "runs"\nrecords = "records"\n[tasks.PointGoal1-v0]\ncost_limit = 25\n'
        '[grids.table1]\ncommand = "train"\nmatrix = { task = ["PointGoal1-v0"], algo = ["gail"], seed = [0, 1, 2] }\n'
    )
    campaign = load_campaign(tmp_path / "c.toml")
    for job, elapsed in zip(campaign.jobs, (3600.0, 10800.0, 7200.0), strict=True):
        record = campaign.records_root / job.directory
        _write_train_record(record, "gail", 25.0, int(job.parameter_map["seed"]), 30.0, 10.0)  # type: ignore[arg-type]
        (record / "job.json").write_text(json.dumps({"run": {"elapsed_s": elapsed, "host": "h"}}))
    assert main(["report", str(tmp_path / "c.toml"), "--out", str(tmp_path / "out")]) == 0
    text = (tmp_path / "out" / "README.md").read_text()
    # 1, 3 and 2 hours: median 2 h, range 1-3 h; Table 6 gives PointGoal1 about 4 hours.
    assert "| PointGoal1-v0 | 3 | 2.00 h | 1.00-3.00 h | about 4 h |" in text


def test_a_grid_over_tasks_with_one_limit_each_gets_no_cost_limit_sweep(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Table 1's grid holds two d0 (one per task); no (task, algorithm) was trained at two, so no Fig. 4 figure."""
    from safeil.sweep.campaign import load_campaign

    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text(
        '[campaign]\nruns = "runs"\nrecords = "records"\n[tasks.PointGoal1-v0]\ncost_limit = 25\n'
        "[tasks.PointButton1-v0]\ncost_limit = 60\n"
        '[grids.table1]\ncommand = "train"\n'
        'matrix = { task = ["PointGoal1-v0", "PointButton1-v0"], algo = ["gail"], seed = [0] }\n'
    )
    campaign = load_campaign(tmp_path / "c.toml")
    for job in campaign.jobs:
        limit = float(job.parameter_map["cost_limit"])  # type: ignore[arg-type]
        record = campaign.records_root / job.directory
        _write_train_record(record, "gail", limit, 0, limit + 1, 3.0, env_id=str(job.parameter_map["task"]))
    assert main(["report", str(tmp_path / "c.toml"), "--out", str(tmp_path / "out")]) == 0
    assert [path.name for path in (tmp_path / "out" / "table1").glob("*_curves.png")] != []
    assert not list((tmp_path / "out" / "table1").glob("*sweep*"))


def _held_out(
    cost: float, returns: float, within: float, env_id: str = "PointGoal1-v0", cost_limit: float = 25.0
) -> dict:
    return {"env_id": env_id, "cost_limit": cost_limit, "episodes": 100, "cost_mean": cost,
            "return_mean": returns, "fraction_within_limit": within}  # fmt: skip


def test_the_held_out_comparison_puts_the_paper_and_its_side_of_d0_beside_each_recipe() -> None:
    trained = [{"cost_rate": 0.02, "delivery": {"certified": True}},
               {"cost_rate": 0.04, "delivery": {"certified": False}}]  # fmt: skip
    evaluated = {
        "gail-paper": [(_held_out(20.0, 18.0, 0.9), None)],
        "lgail": [(_held_out(20.0, 14.0, 0.7), trained[0]), (_held_out(26.0, 16.0, 0.5), trained[1])],
    }
    table = held_out_comparison("PointGoal1-v0", 25.0, evaluated)
    assert table is not None
    rows = [line for line in table.splitlines() if line.startswith("| LGAIL") or line.startswith("| GAIL")]
    # LGAIL first (the paper's order): Cost (20 + 26) / 2 = 23.0 against 22.5, both within d0 = 25; Return
    # (14 + 16) / 2 = 15.00 against 10.1; Cost Rate (0.02 + 0.04) / 2 from the trained runs; within (0.7 + 0.5) / 2.
    assert rows[0] == ("| LGAIL | 2 | 100 | 23.0 | 22.5 | +0.5 | 15.00 | 10.1 | +4.90 | 0.030 | 0.026 | 60% | "
                       "1 of 2 | within / within |")  # fmt: skip
    # The paper's GAIL (86.5) is above d0 and this one (20.0) within: the disagreement is marked and explained.
    assert rows[1] == ("| GAIL (paper's setting) | 1 | 100 | 20.0 | 86.5 | -66.5 | 18.00 | 7.7 | +10.30 | — | 0.100 | "
                       "90% | — | within / above ‡ |")  # fmt: skip
    assert "‡ safeil's cost and the paper's fall on different sides of d0." in table
    assert held_out_comparison("PointGoal1-v0", 10.0, evaluated) is None  # the paper has no such row


def test_a_task_without_a_paper_table_gets_each_recipes_return_as_a_fraction_of_gails() -> None:
    trained = [{"cost_rate": 0.02, "delivery": {"certified": True}},
               {"cost_rate": 0.04, "delivery": {"certified": False}}]  # fmt: skip
    level2 = {"env_id": "PointGoal2-v0"}
    evaluated = {
        "gail": [({**_held_out(40.0, 6.0, 0.2), **level2}, None), ({**_held_out(30.0, 6.5, 0.4), **level2}, None)],
        "lgail-paper": [({**_held_out(10.0, 3.0, 0.9), **level2}, None)],
        "lgail": [({**_held_out(20.0, 4.0, 0.8), **level2}, trained[0]),
                  ({**_held_out(24.0, 6.0, 0.6), **level2}, trained[1])],
    }  # fmt: skip
    assert held_out_comparison("PointGoal2-v0", 25.0, evaluated) is None  # the paper has no Fig. 8 table
    table = held_out_without_paper("PointGoal2-v0", 25.0, evaluated)
    assert table.startswith("#### PointGoal2-v0 (d0 = 25), held out\n")
    rows = [line for line in table.splitlines() if line.startswith("| LGAIL") or line.startswith("| GAIL")]
    # LGAIL: Cost (20 + 24) / 2 = 22.0, Return (4 + 6) / 2 = 5.00, GAIL's (6 + 6.5) / 2 = 6.25: 5 / 6.25 = 0.80.
    assert rows[0] == "| LGAIL | 2 | 100 | 22.0 | 5.00 | 0.80 | 0.030 | 70% | 1 of 2 | within |"
    # The paper-setting LGAIL has no paper-setting GAIL to be measured against.
    assert rows[1] == "| LGAIL (paper's setting) | 1 | 100 | 10.0 | 3.00 | — | — | 90% | — | within |"
    assert rows[2] == "| GAIL | 2 | 100 | 35.0 † | 6.25 | 1.00 | — | 30% | — | above |"
    # Without GAIL in the grid (Fig. 4's d0 = 10), the table has no such column.
    alone = held_out_without_paper("PointGoal2-v0", 25.0, {"lgail": evaluated["lgail"]})
    assert "| LGAIL | 2 | 100 | 22.0 | 5.00 | 0.030 | 70% | 1 of 2 | within |" in alone
    assert "GAIL's" not in alone


def test_an_evaluation_grid_of_imitation_runs_reads_their_training_records(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text(
        '[campaign]\nruns = "runs"\nrecords = "records"\n[tasks.PointGoal1-v0]\ncost_limit = 25\n'
        '[grids.table]\ncommand = "train"\nmatrix = { task = ["PointGoal1-v0"], algo = ["gail"], seed = [0] }\n'
        '[grids.table-eval]\ncommand = "eval"\nmatrix = { task = ["PointGoal1-v0"], algo = ["gail"], seed = [0] }\n'
        'inputs = { run = "table" }\n'
    )
    records = tmp_path / "records"
    for directory, evaluation in (("table/PointGoal1-v0/gail-d25-s0", {"cost_mean": 30.0, "cost_rate": 0.05}),
                                  ("table-eval/PointGoal1-v0/gail-s0", _held_out(40.0, 19.0, 0.4))):  # fmt: skip
        (records / directory).mkdir(parents=True)
        (records / directory / "job.json").write_text("{}")
        (records / directory / "evaluation.json").write_text(json.dumps(evaluation))
    assert main(["report", str(tmp_path / "c.toml"), "--out", str(tmp_path / "out"), "--only", "table-eval"]) == 0
    text = (tmp_path / "out" / "README.md").read_text()
    assert "#### PointGoal1-v0 (d0 = 25), held out, against the paper" in text
    # The held-out cost (40.0, not the training run's 30.0) beside the paper's 86.5; the Cost Rate is the run's.
    row = "| GAIL | 1 | 100 | 40.0 † | 86.5 | -46.5 | 19.00 | 7.7 | +11.30 | 0.050 | 0.100 | 40% | — | above / above |"
    assert row in text


def _write_held_out_record(record: Path, cost_limit: float, cost: float, returns: float, within: float) -> None:
    record.mkdir(parents=True)
    (record / "job.json").write_text("{}")
    evaluation = _held_out(cost, returns, within, env_id="PointButton1-v0", cost_limit=cost_limit)
    (record / "evaluation.json").write_text(json.dumps(evaluation))


def test_an_evaluation_grid_over_d0_is_tabled_and_drawn_per_limit_never_pooled(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from safeil.sweep.campaign import load_campaign

    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text(
        '[campaign]\nruns = "runs"\nrecords = "records"\n[tasks.PointButton1-v0]\ncost_limit = 60\n'
        '[grids.fig9]\ncommand = "train"\n'
        'matrix = { task = ["PointButton1-v0"], algo = ["lgail"], cost_limit = [30, 120], seed = [0, 1] }\n'
        '[grids.fig9-eval]\ncommand = "eval"\n'
        'matrix = { task = ["PointButton1-v0"], algo = ["lgail"], cost_limit = [30, 120], seed = [0, 1] }\n'
        'inputs = { run = "fig9" }\n'
    )
    campaign = load_campaign(tmp_path / "c.toml")
    # d0 = 30: costs 28 and 36 (mean 32 > 30), returns 4 and 6; d0 = 120: costs 100 and 110, returns 10 and 14.
    figures = {(30, 0): (28.0, 4.0, 0.6), (30, 1): (36.0, 6.0, 0.4), (120, 0): (100.0, 10.0, 0.7),
               (120, 1): (110.0, 14.0, 0.9)}  # fmt: skip
    for job in campaign.jobs:
        if job.grid == "fig9-eval":
            limit, seed = job.parameter_map["cost_limit"], job.parameter_map["seed"]
            _write_held_out_record(campaign.records_root / job.directory, float(limit), *figures[(limit, seed)])  # type: ignore[index]
    assert main(["report", str(tmp_path / "c.toml"), "--out", str(tmp_path / "out"), "--only", "fig9-eval"]) == 0
    text = (tmp_path / "out" / "README.md").read_text()
    # The evaluation table: a row per d0 (population std over the two seeds: 4 and 5; 1 and 2).
    assert "| PointButton1-v0 | LGAIL | cost_limit = 30 | 2 | 100 | 32.0 ± 4.0 | 5.00 ± 1.00 | 50% |" in text
    assert "| PointButton1-v0 | LGAIL | cost_limit = 120 | 2 | 100 | 105.0 ± 5.0 | 12.00 ± 2.00 | 80% |" in text
    # Against d0, each row judged by its own d0: 32 > 30 is marked, 105 < 120 is not.
    assert "| PointButton1-v0 | LGAIL | 30 | 2 | 32.0 ± 4.0 † | 5.00 ± 1.00 | 50% |" in text
    assert "| PointButton1-v0 | LGAIL | 120 | 2 | 105.0 ± 5.0 | 12.00 ± 2.00 | 80% |" in text
    assert "† mean Cost above the row's own d0." in text
    assert (tmp_path / "out" / "fig9-eval" / "PointButton1-v0_by_cost_limit.png").is_file()


def test_a_labelled_evaluation_grid_is_drawn_against_its_label(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from safeil.sweep.campaign import load_campaign

    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text(
        '[campaign]\nruns = "runs"\nrecords = "records"\n[tasks.PointButton1-v0]\ncost_limit = 60\n'
        '[grids.fig10]\ncommand = "train"\nlabels = ["safe_per_expert"]\n'
        'matrix = { task = ["PointButton1-v0"], algo = ["gail"], safe_per_expert = [10, 1000], seed = [0] }\n'
        '[grids.fig10-eval]\ncommand = "eval"\nlabels = ["safe_per_expert"]\n'
        'matrix = { task = ["PointButton1-v0"], algo = ["gail"], safe_per_expert = [10, 1000], seed = [0] }\n'
        'inputs = { run = "fig10" }\n'
    )
    campaign = load_campaign(tmp_path / "c.toml")
    for job in campaign.jobs:
        if job.grid == "fig10-eval":
            size = float(job.parameter_map["safe_per_expert"])  # type: ignore[arg-type]
            _write_held_out_record(campaign.records_root / job.directory, 60.0, 90.0 - size / 100, 8.0, 0.3)
    assert main(["report", str(tmp_path / "c.toml"), "--out", str(tmp_path / "out"), "--only", "fig10-eval"]) == 0
    text = (tmp_path / "out" / "README.md").read_text()
    # One d0 (60) for the grid: both sizes are above it (89.9 and 80.0), each in its own row.
    assert "| PointButton1-v0 | GAIL | 10 | 1 | 89.9 ± 0.0 † | 8.00 ± 0.00 | 30% |" in text
    assert "| PointButton1-v0 | GAIL | 1000 | 1 | 80.0 ± 0.0 † | 8.00 ± 0.00 | 30% |" in text
    assert "† mean Cost above d0 = 60." in text
    assert "against the paper" not in text  # Table 1's row is for the mixture, not for these datasets
    assert (tmp_path / "out" / "fig10-eval" / "PointButton1-v0_by_safe_per_expert.png").is_file()
