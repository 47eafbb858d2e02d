"""A job on disk: its state, the command line it runs, and the paths its dependents read.

Paths inside a command line are relative to the campaign's runs root (the subprocess's working
directory), so that what a run records (``imitation.json``'s dataset, a recipe's experts) never holds a
machine's absolute path.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

from safeil._processes import process_alive
from safeil.algos.run_lock import LOCK_FILE
from safeil.algos.runs import CHECKPOINT_FILE, CONFIG_FILE, EVALUATION_FILE, PREVIOUS_CHECKPOINT_FILE, PROGRESS_FILE
from safeil.sweep.campaign import Job
from safeil.sweep.commands import (
    CARRY_FILE,
    DATASET_FILE,
    DATASET_PRODUCT,
    EVALUATION_PRODUCT,
    JOB_FILE,
    POLICY_FILE,
    RECIPE_FILE,
    RUN_PRODUCT,
)

RUNNING_MARKER = ".sweep-running"
"""Written in a job's run directory by the worker running it (its host and PID), removed when it ends."""

RECIPE_EXPERT_SEED_STRIDE = 100_000
"""Expert k (from 1) of a ``data build`` job collects from reset seed k x this, as the shipped recipes do."""

DONE, FINISHED, RUNNING, PARTIAL, TO_DO = "done", "finished", "running", "partial", "to do"
"""Job states: ``done`` has its record; ``finished`` has its product but no record yet; ``running`` is held
by a live worker on this host; ``partial`` holds a checkpoint to resume, or has a carry of one
(``safeil.sweep.carry``); ``to do`` has nothing."""


@dataclass(frozen=True)
class Roots:
    """Where a campaign's jobs write: ``runs`` (large artefacts), ``records`` (the committed part) and
    ``carry`` (None: not kept; the resumable state of stopped runs, committed too: ``safeil.sweep.carry``)."""

    runs: Path
    records: Path
    carry: Path | None = None

    def run(self, job: Job) -> Path:
        return self.runs / job.directory

    def record(self, job: Job) -> Path:
        return self.records / job.directory

    def carried(self, job: Job) -> Path | None:
        """The job's carry directory, when the campaign keeps carries and the job's command may be carried."""
        return self.carry / job.directory if self.carry is not None and job.command.carried else None


def product_complete(job: Job, roots: Roots) -> bool:
    """Whether the job's product is complete in its run directory."""
    directory = roots.run(job)
    if job.command.product == DATASET_PRODUCT:
        return (directory / DATASET_FILE).is_file()
    if job.command.product == EVALUATION_PRODUCT or job.command.name == "train":
        return (directory / EVALUATION_FILE).is_file()
    return _training_complete(directory)


def _training_complete(directory: Path) -> bool:
    """An expert run is complete when its progress reaches the total steps of its config."""
    try:
        config = json.loads((directory / CONFIG_FILE).read_text())
        lines = (directory / PROGRESS_FILE).read_text().splitlines()
    except (OSError, ValueError):
        return False
    if len(lines) < 2:
        return False
    header, last = lines[0].split(","), lines[-1].split(",")
    try:
        steps = float(last[header.index("env_steps")])
    except (ValueError, IndexError):
        return False
    return steps >= float(config["total_steps"])


def has_checkpoint(job: Job, roots: Roots) -> bool:
    directory = roots.run(job)
    return (directory / CHECKPOINT_FILE).is_file() or (directory / PREVIOUS_CHECKPOINT_FILE).is_file()


def has_carry(job: Job, roots: Roots) -> bool:
    directory = roots.carried(job)
    return directory is not None and (directory / CARRY_FILE).is_file()


def held_by_live_process(path: Path) -> bool:
    """Whether the marker or lock file ``path`` names a live process on this host other than this one. A
    file left by a process that was killed (its pid gone) holds nothing."""
    try:
        text = path.read_text().split()
    except OSError:
        return False
    return bool(text) and text[0].isdigit() and int(text[0]) != os.getpid() and process_alive(int(text[0]))


def running_here(job: Job, roots: Roots) -> bool:
    """Whether a live process on this host holds the job (its worker's marker or its run lock)."""
    directory = roots.run(job)
    return any(held_by_live_process(directory / name) for name in (RUNNING_MARKER, LOCK_FILE))


def job_state(job: Job, roots: Roots) -> str:
    """One of the job states (see ``DONE``)."""
    if (roots.record(job) / JOB_FILE).is_file():
        return DONE
    if running_here(job, roots):
        return RUNNING
    if product_complete(job, roots):
        return FINISHED
    if has_checkpoint(job, roots) or has_carry(job, roots):
        return PARTIAL
    return TO_DO


def product_path(job: Job, roots: Roots) -> str:
    """The path a dependent passes on its command line: relative to the runs root when the product is
    there, else (a run whose checkpoints are gone, as in a fresh clone) the record's slim policy, relative to
    the runs root too."""
    if job.command.product == DATASET_PRODUCT:
        return f"{job.directory}/{DATASET_FILE}"
    if job.command.product == EVALUATION_PRODUCT:
        return f"{job.directory}/{EVALUATION_FILE}"
    if has_checkpoint(job, roots) or not (roots.record(job) / POLICY_FILE).is_file():
        return job.directory
    return os.path.relpath(roots.record(job) / POLICY_FILE, roots.runs)


def _option_words(key: str, value: Any) -> list[str]:
    flag = "--" + key.replace("_", "-")
    if isinstance(value, bool):
        return [flag] if value else []
    if isinstance(value, list | tuple):
        return [flag, *(_text(item) for item in value)]
    return [flag, _text(value)]


def _text(value: Any) -> str:
    if isinstance(value, float) and value == int(value) and abs(value) < 1e15:
        return str(int(value))
    return str(value)


def recipe_document(job: Job, expert_paths: Sequence[str]) -> dict[str, Any]:
    """The recipe a ``data build`` job writes. Option ``recipe`` names a base (one of
    ``safeil.data.recipes.PAPER_MIXTURES``); the job's other options and parameters override its fields, its
    task is ``env_id``, its cost limit ``label_limit``, and its experts come from the ``experts`` input, with
    the base's names and seeds (without a base, expert k collects from reset seed k x 100,000)."""
    from safeil.data.recipes import PAPER_MIXTURES

    parameters = job.parameter_map
    options = dict(job.options)
    base: dict[str, Any] = {}
    if "recipe" in options:
        name = str(options.pop("recipe"))
        if name not in PAPER_MIXTURES:
            raise ValueError(f"{job.directory}: recipe {name!r} is not one of {', '.join(PAPER_MIXTURES)}")
        base = PAPER_MIXTURES[name].to_dict()
    sources = base.pop("experts", [])
    if len(sources) != len(expert_paths):
        sources = [
            {"name": f"expert-{index + 1}", "seed": (index + 1) * RECIPE_EXPERT_SEED_STRIDE}
            for index in range(len(expert_paths))
        ]
    fields = {key: value for key, value in parameters.items() if key not in ("task", "cost_limit", *job.labels)}
    return {
        **base,
        "name": f"{parameters['task']}-{job.grid}",
        "env_id": parameters["task"],
        "label_limit": float(parameters["cost_limit"]),
        **fields,
        **options,
        "experts": [
            {"name": source["name"], "checkpoint": path, "seed": source["seed"]}
            for source, path in zip(sources, expert_paths, strict=True)
        ],
    }


def command_line(job: Job, roots: Roots, inputs: Mapping[str, Sequence[str]]) -> list[str]:
    """The ``safeil`` arguments of the job, given its inputs' product paths (see :func:`product_path`)."""
    spec = job.command
    words = list(spec.words)
    for role, option in spec.input_options.items():
        if option == "" and role in inputs:
            words.extend(inputs[role])
    if spec.name == "data build":
        words += [f"{job.directory}/{RECIPE_FILE}", "--experts-root", "."]
    else:
        for key, value in job.parameters if spec.passes_parameters else ():
            if key in job.labels:
                continue
            if key == "task":
                words += ["--env", str(value)] if spec.takes_env else []
            elif key != "cost_limit" or spec.takes_cost_limit:
                words += _option_words(key, value)
        for key, value in job.options.items():
            words += _option_words(key, value)
    for role, option in spec.input_options.items():
        if option and role in inputs:
            words += [option, *inputs[role]]
    if spec.name == "data collect" and "name" not in job.options and job.inputs.get("expert"):
        # The trajectories are named after the expert's job, not after the file it is read from (its run's
        # checkpoint here, its record's policy on a fresh clone), so that a rebuild holds the same ones.
        words += ["--name", PurePosixPath(job.inputs["expert"][0]).name]
    if spec.product == RUN_PRODUCT:
        words += ["--out", job.directory, "--no-progress"]
        if has_checkpoint(job, roots):
            words.append("--resume")
    elif spec.product == DATASET_PRODUCT:
        words += ["--out", f"{job.directory}/{DATASET_FILE}"]
        if spec.name in ("data build", "data collect"):
            words.append("--no-progress")
    else:
        words.append("--json")
    return words
