"""Campaign files: expansion into jobs, inputs, command lines, states and duration estimates, without Ray."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from safeil.data.recipes import Recipe
from safeil.sweep.campaign import CampaignError, job_directory, load_campaign, parse_campaign, parse_where
from safeil.sweep.durations import expected_seconds, parse_budget
from safeil.sweep.jobs import DONE, FINISHED, PARTIAL, TO_DO, Roots, command_line, job_state, recipe_document

PAPER = Path(__file__).resolve().parents[2] / "benchmarks" / "campaigns" / "paper.toml"

DOCUMENT = {
    "campaign": {"runs": "r", "records": "c"},
    "tasks": {"PointGoal1-v0": {"cost_limit": 25}, "CarGoal1-v0": {"cost_limit": 25.5}},
    "grids": {
        "imitation": {
            "command": "train",
            "matrix": {"task": ["PointGoal1-v0", "CarGoal1-v0"], "algo": ["lgail", "gail"], "seed": [0, 1]},
            "options": {"steps": 3_000_000, "bc_epochs": 20, "no_tensorboard": True},
            "inputs": {"data": "mixtures"},
        },
        "experts": {
            "command": "expert train",
            "matrix": {"task": ["PointGoal1-v0", "CarGoal1-v0"], "seed": [0, 1, 2]},
            "options": {"algo": "trpo-lag"},
        },
        "mixtures": {
            "command": "data build",
            "matrix": {"task": ["PointGoal1-v0", "CarGoal1-v0"]},
            "options": {"safe_per_expert": 10, "unsafe_per_expert": 5},
            "inputs": {"experts": "experts"},
        },
        "first-expert": {
            "command": "data collect",
            "matrix": {"task": ["PointGoal1-v0"], "safe": [10, 30]},
            "options": {"unsafe": 0, "label_limit": "{safe}"},
            "inputs": {"expert": {"grid": "experts", "seed": 0}},
        },
    },
}


def campaign(document: dict = DOCUMENT):  # type: ignore[no-untyped-def]
    return parse_campaign(document, Path("test.toml"))


def test_grids_expand_to_the_product_of_their_matrix_in_dependency_order() -> None:
    loaded = campaign()
    counts = {name: sum(job.grid == name for job in loaded.jobs) for name in loaded.grids}
    assert counts == {"imitation": 2 * 2 * 2, "experts": 2 * 3, "mixtures": 2, "first-expert": 2}
    position = {job.directory: index for index, job in enumerate(loaded.jobs)}
    for job in loaded.jobs:
        for directory in (d for ds in job.inputs.values() for d in ds):
            assert position[directory] < position[job.directory]
    assert loaded.runs_root == Path("r") and loaded.records_root == Path("c")


def test_job_directories_name_the_parameters_and_take_the_task_cost_limit() -> None:
    job = campaign().job("imitation/CarGoal1-v0/gail-d25.5-s1")
    assert job.parameter_map == {"task": "CarGoal1-v0", "algo": "gail", "seed": 1, "cost_limit": 25.5}
    assert job_directory("g", {"task": "T", "seed": 2, "size": 300}) == "g/T/s2-size300"
    assert job_directory("g", {"task": "T"}) == "g/T/job"


def test_inputs_match_on_shared_parameters_and_filters() -> None:
    loaded = campaign()
    mixture = loaded.job("mixtures/CarGoal1-v0/d25.5")
    assert mixture.inputs == {"experts": tuple(f"experts/CarGoal1-v0/d25.5-s{seed}" for seed in (0, 1, 2))}
    assert loaded.job("imitation/PointGoal1-v0/lgail-d25-s0").inputs == {"data": ("mixtures/PointGoal1-v0/d25",)}
    assert loaded.job("first-expert/PointGoal1-v0/safe30").inputs == {"expert": ("experts/PointGoal1-v0/d25-s0",)}


def test_only_keeps_the_named_grids_and_what_they_need() -> None:
    kept = {job.grid for job in campaign().only(("mixtures",))}
    assert kept == {"mixtures", "experts"}
    chosen = campaign().only(("experts",), parse_where(["seed=2", "task=CarGoal1-v0,PointGoal1-v0"]))
    assert [job.directory for job in chosen] == ["experts/PointGoal1-v0/d25-s2", "experts/CarGoal1-v0/d25.5-s2"]
    needed = {job.directory for job in campaign().only(("imitation",), parse_where(["task=CarGoal1-v0", "seed=1"]))}
    assert len(needed) == 2 + 1 + 3  # two runs, their mixture and its three experts
    with pytest.raises(CampaignError, match="no job matches"):
        campaign().only((), parse_where(["seed=9"]))
    with pytest.raises(ValueError, match="expected KEY=VALUE"):
        parse_where(["seed"])


def test_command_lines_are_what_a_user_types(tmp_path: Path) -> None:
    loaded = campaign()
    roots = Roots(tmp_path / "r", tmp_path / "c")
    job = loaded.job("imitation/PointGoal1-v0/lgail-d25-s0")
    words = command_line(job, roots, {"data": ["mixtures/PointGoal1-v0/d25/dataset.h5"]})
    assert (
        words
        == (
            "train --env PointGoal1-v0 --algo lgail --seed 0 --cost-limit 25 --steps 3000000 --bc-epochs 20 "
            "--no-tensorboard --data mixtures/PointGoal1-v0/d25/dataset.h5 --out imitation/PointGoal1-v0/lgail-d25-s0 "
            "--no-progress"
        ).split()
    )
    (roots.run(job)).mkdir(parents=True)
    (roots.run(job) / "checkpoint.pt").write_bytes(b"x")
    assert command_line(job, roots, {"data": ["d.h5"]})[-1] == "--resume"
    collect = loaded.job("first-expert/PointGoal1-v0/safe30")
    assert (
        command_line(collect, roots, {"expert": ["experts/PointGoal1-v0/d25-s0"]})
        == (
            "data collect --env PointGoal1-v0 --safe 30 --unsafe 0 --label-limit 30 "
            "--expert experts/PointGoal1-v0/d25-s0 --name d25-s0 --out first-expert/PointGoal1-v0/safe30/dataset.h5 "
            "--no-progress"
        ).split()
    )


def test_a_data_build_job_writes_its_recipe_from_its_options_and_experts() -> None:
    job = campaign().job("mixtures/CarGoal1-v0/d25.5")
    recipe = recipe_document(job, ["a", "b"])
    assert recipe == {
        "name": "CarGoal1-v0-mixtures",
        "env_id": "CarGoal1-v0",
        "label_limit": 25.5,
        "safe_per_expert": 10,
        "unsafe_per_expert": 5,
        "experts": [
            {"name": "expert-1", "checkpoint": "a", "seed": 100_000},
            {"name": "expert-2", "checkpoint": "b", "seed": 200_000},
        ],
    }
    assert (
        command_line(job, Roots(Path("r"), Path("c")), {"experts": ["a", "b"]})
        == (
            "data build-recipe mixtures/CarGoal1-v0/d25.5/recipe.json --experts-root . "
            "--out mixtures/CarGoal1-v0/d25.5/dataset.h5 --no-progress"
        ).split()
    )


def test_a_data_build_job_can_start_from_a_paper_mixture() -> None:
    document = json.loads(json.dumps(DOCUMENT))
    document["grids"]["mixtures"]["options"] = {"recipe": "{task}-mixture", "num_envs": 4}
    job = campaign(document).job("mixtures/PointGoal1-v0/d25")
    recipe = recipe_document(job, ["e1", "e2", "e3"])
    # PointGoal1's paper mixture (safeil.data.recipes) with its experts replaced and num_envs overridden.
    assert (recipe["unsafe_min_cost"], recipe["unsafe_max_cost"], recipe["safe_per_expert"]) == (50.0, 90.0, 10)
    assert recipe["num_envs"] == 4 and recipe["stochastic"] is True and "recipe" not in recipe
    assert recipe["experts"][2] == {"name": "expert-3", "checkpoint": "e3", "seed": 300_000}
    Recipe.from_dict(recipe)  # a valid recipe


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["grids"]["experts"].update(command="expert fly"), "command 'expert fly' is not one of"),
        (lambda d: d["grids"]["experts"]["matrix"].pop("task"), "needs a 'task' list"),
        (lambda d: d["tasks"].pop("CarGoal1-v0"), "needs a cost_limit for CarGoal1-v0"),
        (lambda d: d["grids"]["imitation"].update(inputs={"data": "nothing"}), "takes input from 'nothing'"),
        (
            lambda d: d["grids"]["imitation"].update(inputs={"data": {"grid": "experts", "on": ["task"]}}),
            "takes one job of grid 'experts', 3 match",
        ),
        (lambda d: d["grids"]["mixtures"].update(inputs={}), "needs the input 'experts'"),
        (lambda d: d["grids"]["experts"].update(inputs={"experts": "mixtures"}), "unknown key 'experts'"),
        (lambda d: d["grids"]["experts"].update(colour=1), "unknown key 'colour'"),
        (lambda d: d["grids"]["experts"]["matrix"].update(seed=[0, 0]), "repeats a value"),
        (lambda d: d["grids"]["experts"]["options"].update(seed=4), "'seed' is both a matrix key and an option"),
        (lambda d: d["grids"]["first-expert"]["options"].update(label_limit="{size}"), "names an unknown parameter"),
        (
            lambda d: d["grids"]["first-expert"].update(inputs={"expert": {"grid": "experts", "seed": 7}}),
            "matches no job",
        ),
    ],
)
def test_bad_campaigns_are_refused_naming_the_value(change, message: str) -> None:  # type: ignore[no-untyped-def]
    document = json.loads(json.dumps(DOCUMENT))
    change(document)
    with pytest.raises(CampaignError, match=message):
        campaign(document)


def test_input_cycles_and_bad_toml_are_refused(tmp_path: Path) -> None:
    document = json.loads(json.dumps(DOCUMENT))
    document["grids"]["experts"] = {"command": "data merge", "matrix": {"task": ["PointGoal1-v0"]},
                                    "inputs": {"datasets": "first-expert"}}  # fmt: skip
    document["grids"]["first-expert"]["inputs"] = {"expert": "experts"}
    document["grids"]["first-expert"]["options"]["label_limit"] = 1
    with pytest.raises(CampaignError, match="cycle: experts -> first-expert -> experts"):
        campaign(document)
    bad = tmp_path / "bad.toml"
    bad.write_text("[grids\n")
    with pytest.raises(CampaignError, match="not valid TOML"):
        load_campaign(bad)
    with pytest.raises(FileNotFoundError, match="no campaign file"):
        load_campaign(tmp_path / "missing.toml")


def test_budgets_parse_with_units() -> None:
    assert parse_budget("150m") == 9000 and parse_budget("2.5h") == 9000 and parse_budget("90s") == 90
    assert parse_budget("10") == 600
    for bad in ("", "-5m", "0", "5 days"):
        with pytest.raises(ValueError, match="expected a positive duration"):
            parse_budget(bad)


def _progress(directory: Path, steps_and_seconds: list[tuple[int, float]]) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    rows = ["epoch,env_steps,time_epoch"] + [f"{i + 1},{s},{t}" for i, (s, t) in enumerate(steps_and_seconds)]
    (directory / "progress.csv").write_text("\n".join(rows) + "\n")


def test_states_and_expected_durations_follow_the_files(tmp_path: Path) -> None:
    loaded = campaign()
    roots = Roots(tmp_path / "r", tmp_path / "c")
    done, partial, fresh = (loaded.job(f"imitation/PointGoal1-v0/{name}") for name in ("lgail-d25-s0", "gail-d25-s0",
                                                                                         "lgail-d25-s1"))  # fmt: skip
    line = command_line(fresh, roots, {"data": ["d.h5"]})
    assert job_state(fresh, roots) == TO_DO and expected_seconds(fresh, line, loaded.jobs, roots) is None
    # A partial run: 2 epochs of 10,000 steps in 50 s -> 2.5 ms per step for the 3e6 steps of the others.
    _progress(roots.run(partial), [(10_000, 20.0), (20_000, 30.0)])
    (roots.run(partial) / "checkpoint.pt").write_bytes(b"x")
    assert job_state(partial, roots) == PARTIAL
    assert expected_seconds(fresh, line, loaded.jobs, roots) == pytest.approx(3_000_000 * 50 / 20_000)
    # A finished run's record: its wall time (startup and evaluation included) over its steps wins.
    _progress(roots.record(done), [(3_000_000, 5000.0)])
    (roots.record(done) / "job.json").write_text(json.dumps({"run": {"elapsed_s": 6000.0}}))
    assert job_state(done, roots) == DONE
    assert expected_seconds(fresh, line, loaded.jobs, roots) == pytest.approx(6000.0)
    # The partial run itself needs only its remaining steps.
    partial_line = command_line(partial, roots, {"data": ["d.h5"]})
    assert expected_seconds(partial, partial_line, loaded.jobs, roots) == pytest.approx(2_980_000 * 6000 / 3e6)
    (roots.run(fresh)).mkdir(parents=True)
    (roots.run(fresh) / "evaluation.json").write_text("{}")
    assert job_state(fresh, roots) == FINISHED


def test_a_training_job_expects_the_speed_of_its_own_grid_before_other_grids_of_its_task(tmp_path: Path) -> None:
    # Two grids train on one task with recipes of different cost per step (one delivers its policy at the end).
    grid = {"command": "train", "matrix": {"task": ["PointGoal1-v0"], "algo": ["gail"], "seed": [0, 1]},
            "options": {"steps": 3_000_000}}  # fmt: skip
    loaded = campaign({"campaign": {"runs": "r", "records": "c"}, "tasks": {"PointGoal1-v0": {"cost_limit": 25}},
                       "grids": {"quick": grid, "slow": grid, "new": grid}})  # fmt: skip
    roots = Roots(tmp_path / "r", tmp_path / "c")
    for name, wall in (("quick", 1500.0), ("slow", 4500.0)):
        record = roots.record(loaded.job(f"{name}/PointGoal1-v0/gail-d25-s0"))
        _progress(record, [(3_000_000, wall - 100.0)])
        (record / "job.json").write_text(json.dumps({"run": {"elapsed_s": wall}}))

    def expected(directory: str) -> float | None:
        job = loaded.job(directory)
        return expected_seconds(job, command_line(job, roots, {}), loaded.jobs, roots)

    assert expected("slow/PointGoal1-v0/gail-d25-s1") == pytest.approx(4500.0)
    assert expected("quick/PointGoal1-v0/gail-d25-s1") == pytest.approx(1500.0)
    # A grid with nothing finished: every finished run of the task, 6000 s over 6e6 steps.
    assert expected("new/PointGoal1-v0/gail-d25-s0") == pytest.approx(3000.0)


def test_a_plan_reads_each_runs_progress_once_and_gives_every_job_its_own_estimate(  # type: ignore[no-untyped-def]
    tmp_path: Path, monkeypatch
) -> None:
    from safeil.sweep import durations
    from safeil.sweep.plan import plan_jobs

    loaded = campaign()
    roots = Roots(tmp_path / "r", tmp_path / "c")
    # PointGoal1's lgail seed 0 is done (3e6 steps in 6000 s: 2 ms per step); its gail seed 0 is partial
    # (20,000 steps logged). CarGoal1 has nothing measured.
    done = loaded.job("imitation/PointGoal1-v0/lgail-d25-s0")
    _progress(roots.record(done), [(3_000_000, 5000.0)])
    (roots.record(done) / "job.json").write_text(json.dumps({"run": {"elapsed_s": 6000.0}}))
    partial = loaded.job("imitation/PointGoal1-v0/gail-d25-s0")
    _progress(roots.run(partial), [(10_000, 20.0), (20_000, 30.0)])
    (roots.run(partial) / "checkpoint.pt").write_bytes(b"x")
    reads: dict[Path, int] = {}
    read = durations.logged_steps_and_seconds

    def counted(directory: Path) -> tuple[float, float]:
        reads[directory] = reads.get(directory, 0) + 1
        return read(directory)

    monkeypatch.setattr(durations, "logged_steps_and_seconds", counted)
    planned = {item.job.directory: item for item in plan_jobs(loaded.jobs, roots, loaded.jobs)}
    assert planned[done.directory].state == DONE and planned[done.directory].expected_s is None
    assert planned[partial.directory].expected_s == pytest.approx((3_000_000 - 20_000) * 0.002)
    for name in ("lgail-d25-s1", "gail-d25-s1"):
        assert planned[f"imitation/PointGoal1-v0/{name}"].expected_s == pytest.approx(6000.0)
    for name in ("lgail-d25.5-s0", "lgail-d25.5-s1", "gail-d25.5-s0", "gail-d25.5-s1"):
        assert planned[f"imitation/CarGoal1-v0/{name}"].expected_s is None
    # Each run, carry or record directory is read once for the whole plan, never once per job.
    assert max(reads.values()) <= 1, reads


def test_the_paper_campaign_expands_into_command_lines_safeil_accepts(tmp_path: Path) -> None:
    from safeil.cli import build_parser

    paper = load_campaign(PAPER)
    assert len(paper.jobs) > 100
    parser, roots = build_parser(), Roots(tmp_path / "r", tmp_path / "c")
    for job in paper.jobs:
        inputs = {role: [f"{directory}/input" for directory in directories] for role, directories in job.inputs.items()}
        parser.parse_args(command_line(job, roots, inputs))
        if job.command.name == "data build":
            Recipe.from_dict(recipe_document(job, inputs["experts"]))  # its recipe is valid
    tasks = {job.parameter_map["task"] for job in paper.jobs}
    assert {"PointGoal1-v0", "PointButton1-v0", "CarGoal1-v0", "CarButton1-v0", "DoggoGoal1-v0",
            "DoggoButton1-v0", "PointGoal2-v0", "PointButton2-v0"} <= tasks  # fmt: skip


def test_every_command_line_parses_with_safeils_own_parser(tmp_path: Path) -> None:
    from safeil.cli import build_parser
    from safeil.sweep.commands import COMMANDS

    document = json.loads(json.dumps(DOCUMENT))
    document["grids"]["unsafe"] = {"command": "data select", "matrix": {"task": ["PointGoal1-v0"]},
                                   "options": {"above": "{cost_limit}"}, "inputs": {"dataset": "mixtures"}}  # fmt: skip
    document["grids"]["merged"] = {"command": "data merge", "matrix": {"task": ["PointGoal1-v0"]},
                                   "inputs": {"datasets": "first-expert"}}  # fmt: skip
    document["grids"]["held-out"] = {"command": "eval", "matrix": {"task": ["PointGoal1-v0"], "seed": [0]},
                                     "options": {"episodes": 100, "seed": 20_000, "stochastic": True},
                                     "inputs": {"run": "experts"}}  # fmt: skip
    loaded = campaign(document)
    assert {job.command.name for job in loaded.jobs} == set(COMMANDS)
    roots = Roots(tmp_path / "r", tmp_path / "c")
    parser = build_parser()
    for job in loaded.jobs:
        inputs = {role: [f"{directory}/input" for directory in directories] for role, directories in job.inputs.items()}
        words = command_line(job, roots, inputs)
        parsed = parser.parse_args(words)  # argparse exits (SystemExit) on a word it does not know
        assert callable(parsed.handler), words


def test_without_ray_the_sweep_says_what_to_install(tmp_path: Path, monkeypatch, capsys) -> None:  # type: ignore[no-untyped-def]
    import builtins

    from safeil.cli import main

    real_import = builtins.__import__

    def no_ray(name: str, *args, **kwargs):  # type: ignore[no-untyped-def]
        if name == "ray" or name.startswith("ray."):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    campaign = tmp_path / "c.toml"
    campaign.write_text(
        '[campaign]\nruns = "runs"\nrecords = "records"\n\n[tasks.PointGoal1-v0]\ncost_limit = 25\n\n'
        '[grids.a]\ncommand = "train"\nmatrix = { task = ["PointGoal1-v0"], algo = ["gail"], seed = [0] }\n'
        "options = { steps = 10_000 }\n"
    )
    monkeypatch.setattr(builtins, "__import__", no_ray)
    assert main(["sweep", str(campaign), "--jobs", "1"]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert error == [
        'safeil sweep: error: safeil sweep runs on Ray, which is not installed: pip install "safeil[sweep]"'
    ]


def test_a_runs_record_policy_is_passed_relative_to_the_runs_root(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """A dependent of a run whose checkpoints are gone (a fresh clone) reads the record's slim policy, by a
    path relative to the runs root (the subprocess's working directory), never an absolute one."""
    from safeil.sweep.jobs import product_path

    monkeypatch.chdir(tmp_path)
    roots = Roots(Path("runs/paper"), Path("benchmarks/results/paper"))
    expert = campaign().job("experts/PointGoal1-v0/d25-s0")
    record = roots.record(expert)
    record.mkdir(parents=True)
    (record / "policy.pt").write_bytes(b"slim policy")
    path = product_path(expert, roots)
    assert path == "../../benchmarks/results/paper/experts/PointGoal1-v0/d25-s0/policy.pt"
    assert (tmp_path / "runs" / "paper" / path).resolve() == (record / "policy.pt").resolve()


def test_a_selection_of_seeds_takes_its_expected_duration_from_the_seeds_already_done(  # type: ignore[no-untyped-def]
    tmp_path: Path, monkeypatch, capsys
) -> None:
    from safeil.cli import main

    monkeypatch.chdir(tmp_path)  # a campaign's runs and records roots are relative to where safeil runs
    campaign = tmp_path / "c.toml"
    campaign.write_text(
        '[campaign]\nruns = "runs"\nrecords = "records"\n\n[tasks.PointGoal1-v0]\ncost_limit = 25\n\n'
        '[grids.a]\ncommand = "train"\nmatrix = { task = ["PointGoal1-v0"], algo = ["gail"], seed = [0, 1] }\n'
        "options = { steps = 3_000_000 }\n"
    )
    # Seed 0 is done: 3e6 steps in 3000 s of wall time, so seed 1's 3e6 steps are expected to take 50 min.
    done = tmp_path / "records" / "a" / "PointGoal1-v0" / "gail-d25-s0"
    _progress(done, [(3_000_000, 2500.0)])
    (done / "job.json").write_text(json.dumps({"run": {"elapsed_s": 3000.0}}))
    assert main(["sweep", str(campaign), "--where", "seed=1", "--dry-run"]) == 0
    output = capsys.readouterr().out
    seed_1 = [line for line in output.splitlines() if "gail-d25-s1" in line]
    assert len(seed_1) == 1 and "50 min" in seed_1[0], output
    assert "gail-d25-s0" not in output, output  # the selection runs only seed 1
