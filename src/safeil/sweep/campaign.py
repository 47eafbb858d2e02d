"""Campaign files: named grids of safeil commands, read from TOML and expanded into jobs.

A campaign (``docs/sweep.md``) is a TOML file::

    [campaign]
    runs = "runs/paper"                    # run directories, checkpoints, datasets (not committed)
    records = "benchmarks/results/paper"   # each finished job's small record (committed)
    carry = "benchmarks/results/partial"   # optional: stopped expert runs, resumable elsewhere (committed)

    [tasks.PointGoal1-v0]
    cost_limit = 25                        # a job's cost_limit when its grid's matrix has none

    [grids.experts]
    command = "expert train"
    matrix = { task = ["PointGoal1-v0"], seed = [0, 1, 2] }
    options = { algo = "trpo-lag", steps = 10_000_000 }

    [grids.mixtures]
    command = "data build"
    matrix = { task = ["PointGoal1-v0"] }
    inputs = { experts = "experts" }       # the experts grid's jobs that share this job's task

A grid is the product of its ``matrix`` lists. Each job gets the grid's ``options`` as command-line options
(strings may name the job's parameters: ``"{cost_limit}"``), and, for each input role, the outputs of the
jobs of another grid whose parameters agree with its own on the keys both have (plus the input's ``where``
filters). Relative paths in the ``[campaign]`` table are relative to the working directory.
"""

from __future__ import annotations

import itertools
import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from safeil.sweep.commands import COMMANDS, CommandSpec

DEFAULT_RUNS_ROOT = "runs/{name}"
DEFAULT_RECORDS_ROOT = "records/{name}"
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
ParameterValue = str | int | float | bool


class CampaignError(ValueError):
    """A campaign file that cannot be expanded; the message names the file, the grid and the value."""


@dataclass(frozen=True)
class InputReference:
    """The jobs of ``grid`` that agree with the referring job on the parameters both have (or on those listed
    in ``on``), and on the values in ``where``."""

    grid: str
    where: Mapping[str, ParameterValue] = field(default_factory=dict)
    on: tuple[str, ...] | None = None
    """The parameters to agree on (None: every parameter both jobs have)."""


@dataclass(frozen=True)
class Grid:
    """One named grid: a command over the product of ``matrix``, with fixed ``options`` and ``inputs``."""

    name: str
    command: CommandSpec
    matrix: Mapping[str, tuple[ParameterValue, ...]]
    options: Mapping[str, Any]
    inputs: Mapping[str, InputReference]
    labels: tuple[str, ...] = ()
    """Matrix keys that name and match jobs but are not options of the command (a dataset size that only
    picks the dataset an imitation run trains on)."""


@dataclass(frozen=True)
class Job:
    """One run of one command.

    Attributes:
        grid: the grid it belongs to.
        parameters: its matrix values, with ``cost_limit`` from the task table where the command takes one.
        directory: its run directory, relative to the campaign's runs root (and its record's, relative to
            the records root): ``<grid>/<task>/<name from the other parameters>``.
        options: the command-line options, formatted with the parameters.
        inputs: role -> the directories of the jobs it needs, in their grid's order.
    """

    grid: str
    command: CommandSpec
    parameters: tuple[tuple[str, ParameterValue], ...]
    directory: str
    options: Mapping[str, Any]
    inputs: Mapping[str, tuple[str, ...]]
    labels: tuple[str, ...] = ()

    @property
    def parameter_map(self) -> dict[str, ParameterValue]:
        return dict(self.parameters)

    @property
    def label(self) -> str:
        return self.directory

    @property
    def input_directories(self) -> tuple[str, ...]:
        """The directories of every job it needs, all roles together."""
        return tuple(directory for directories in self.inputs.values() for directory in directories)


@dataclass(frozen=True)
class Campaign:
    """A campaign file, expanded: ``jobs`` in dependency order (every job after the jobs it needs)."""

    name: str
    path: Path
    runs_root: Path
    records_root: Path
    tasks: Mapping[str, Mapping[str, Any]]
    grids: Mapping[str, Grid]
    jobs: tuple[Job, ...]
    carry_root: Path | None = None
    """Where stopped runs are carried (``safeil.sweep.carry``); None: they are not."""

    def job(self, directory: str) -> Job:
        for job in self.jobs:
            if job.directory == directory:
                return job
        raise KeyError(f"no job {directory!r} in campaign {self.name!r}")

    def only(
        self, grid_names: tuple[str, ...] = (), where: Mapping[str, tuple[str, ...]] | None = None
    ) -> tuple[Job, ...]:
        """The jobs of the named grids (all grids when none is named) whose parameters take one of the
        values in ``where`` (compared as text), and, recursively, the jobs they need."""
        unknown = sorted(set(grid_names) - set(self.grids))
        if unknown:
            raise CampaignError(f"{self.path}: no grid {unknown[0]!r}; grids: {', '.join(self.grids)}")
        where = where or {}
        wanted = {
            job.directory
            for job in self.jobs
            if (not grid_names or job.grid in grid_names)
            and all(_text(job.parameter_map.get(key)) in values for key, values in where.items())
        }
        if not wanted:
            raise CampaignError(f"{self.path}: no job matches --only {list(grid_names)} --where {dict(where)}")
        by_directory = {job.directory: job for job in self.jobs}
        pending = list(wanted)
        while pending:
            for needed in by_directory[pending.pop()].input_directories:
                if needed not in wanted:
                    wanted.add(needed)
                    pending.append(needed)
        return tuple(job for job in self.jobs if job.directory in wanted)


def _text(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def parse_where(items: list[str]) -> dict[str, tuple[str, ...]]:
    """``["task=PointGoal1-v0,CarGoal1-v0", "seed=2"]`` -> ``{"task": ("PointGoal1-v0", "CarGoal1-v0"), ...}``."""
    parsed: dict[str, tuple[str, ...]] = {}
    for item in items:
        key, separator, values = item.partition("=")
        if not separator or not key or not values:
            raise ValueError(f"--where {item!r}: expected KEY=VALUE[,VALUE...], e.g. seed=2 or task=PointGoal1-v0")
        parsed[key] = tuple(value.strip() for value in values.split(","))
    return parsed


def load_campaign(path: str | Path) -> Campaign:
    """Read and expand a campaign file.

    Raises:
        FileNotFoundError: when there is no such file.
        CampaignError: for a TOML syntax error or any bad value, naming it.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no campaign file {path}")
    try:
        document = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise CampaignError(f"{path}: not valid TOML ({error})") from None
    return parse_campaign(document, path)


def parse_campaign(document: Mapping[str, Any], path: Path) -> Campaign:
    """Expand a parsed campaign document (``path`` is named in errors and gives the default name)."""
    _only_keys(document, {"campaign", "tasks", "grids"}, f"{path}")
    header = document.get("campaign", {})
    _only_keys(header, {"name", "runs", "records", "carry"}, f"{path}: [campaign]")
    name = str(header.get("name", path.stem))
    tasks = document.get("tasks", {})
    for task, values in tasks.items():
        if not isinstance(values, Mapping):
            raise CampaignError(f"{path}: [tasks.{task}] must be a table, got {values!r}")
    grids_table = document.get("grids")
    if not isinstance(grids_table, Mapping) or not grids_table:
        raise CampaignError(f"{path}: no [grids.NAME] table")
    grids = {grid_name: _parse_grid(grid_name, values, path) for grid_name, values in grids_table.items()}
    jobs = _expand(grids, tasks, path)
    roots = {
        "runs": header.get("runs", DEFAULT_RUNS_ROOT.format(name=name)),
        "records": header.get("records", DEFAULT_RECORDS_ROOT.format(name=name)),
        "carry": header.get("carry"),
    }
    for key, value in roots.items():
        if value is not None and (not isinstance(value, str) or not value.strip()):
            raise CampaignError(f"{path}: [campaign] {key} = {value!r}; expected a directory path (a string)")
    carry_root = None if roots["carry"] is None else Path(roots["carry"])
    for key in ("runs", "records"):
        if carry_root is not None and _overlap(carry_root, Path(roots[key])):
            raise CampaignError(
                f"{path}: [campaign] carry = {roots['carry']!r} overlaps {key} = {roots[key]!r}; expected a "
                "directory of its own (a finished job's carry is deleted)"
            )
    return Campaign(
        name=name,
        path=path,
        runs_root=Path(roots["runs"]),
        records_root=Path(roots["records"]),
        tasks=tasks,
        grids=grids,
        jobs=jobs,
        carry_root=carry_root,
    )


def _overlap(first: Path, second: Path) -> bool:
    """Whether one directory is the other or lies inside it (paths relative to the working directory)."""
    first, second = first.resolve(), second.resolve()
    return first == second or first.is_relative_to(second) or second.is_relative_to(first)


def _only_keys(table: Any, allowed: set[str], where: str) -> None:
    if not isinstance(table, Mapping):
        raise CampaignError(f"{where} must be a table, got {table!r}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise CampaignError(f"{where}: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}")


def _parse_grid(name: str, values: Any, path: Path) -> Grid:
    where = f"{path}: [grids.{name}]"
    if not NAME_PATTERN.match(name):
        raise CampaignError(f"{where}: a grid name is letters, digits, '.', '_' and '-'")
    _only_keys(values, {"command", "matrix", "options", "inputs", "labels"}, where)
    command_name = values.get("command")
    if command_name not in COMMANDS:
        raise CampaignError(f"{where}: command {command_name!r} is not one of {', '.join(COMMANDS)}")
    command = COMMANDS[command_name]
    matrix_table = values.get("matrix", {})
    _only_keys(matrix_table, set(matrix_table), f"{where} matrix")
    if "task" not in matrix_table:
        raise CampaignError(f"{where}: the matrix needs a 'task' list")
    matrix: dict[str, tuple[ParameterValue, ...]] = {}
    for key, entries in matrix_table.items():
        entries = entries if isinstance(entries, list) else [entries]
        if not entries or any(not isinstance(entry, ParameterValue) for entry in entries):
            raise CampaignError(f"{where}: matrix {key} must be a non-empty list of values, got {entries!r}")
        if len(set(entries)) != len(entries):
            raise CampaignError(f"{where}: matrix {key} repeats a value: {entries!r}")
        matrix[key] = tuple(entries)
    options = dict(values.get("options", {}))
    _only_keys(options, set(options), f"{where} options")
    clash = sorted(set(options) & set(matrix))
    if clash and command.passes_parameters:
        raise CampaignError(f"{where}: {clash[0]!r} is both a matrix key and an option")
    inputs: dict[str, InputReference] = {}
    inputs_table = values.get("inputs", {})
    _only_keys(inputs_table, set(command.inputs), f"{where} inputs")
    missing = sorted(set(command.inputs) - set(inputs_table) - set(command.optional_inputs))
    if missing:
        raise CampaignError(f"{where}: command {command.name!r} needs the input {missing[0]!r}")
    for role, reference in inputs_table.items():
        inputs[role] = _parse_input(role, reference, where)
    labels = values.get("labels", [])
    if not isinstance(labels, list) or any(label not in matrix for label in labels):
        raise CampaignError(f"{where}: labels must list matrix keys, got {labels!r}")
    return Grid(name, command, matrix, options, inputs, tuple(labels))


def _parse_input(role: str, reference: Any, where: str) -> InputReference:
    if isinstance(reference, str):
        return InputReference(reference)
    if isinstance(reference, Mapping) and isinstance(reference.get("grid"), str):
        on = reference.get("on")
        if on is not None and (not isinstance(on, list) or not all(isinstance(key, str) for key in on)):
            raise CampaignError(f"{where}: input {role}: 'on' must list parameter names, got {on!r}")
        filters = {key: value for key, value in reference.items() if key not in ("grid", "on")}
        return InputReference(reference["grid"], filters, None if on is None else tuple(on))
    raise CampaignError(f"{where}: input {role} must be a grid name or {{grid = NAME, on = [KEYS], KEY = VALUE}}")


def _job_parameters(grid: Grid, tasks: Mapping[str, Mapping[str, Any]], path: Path) -> list[dict[str, Any]]:
    keys = list(grid.matrix)
    expanded = []
    for values in itertools.product(*(grid.matrix[key] for key in keys)):
        parameters = dict(zip(keys, values, strict=True))
        task = str(parameters["task"])
        if grid.command.takes_cost_limit and "cost_limit" not in parameters:
            limit = tasks.get(task, {}).get("cost_limit")
            if not isinstance(limit, int | float) or isinstance(limit, bool) or not math.isfinite(limit):
                raise CampaignError(
                    f"{path}: [grids.{grid.name}] needs a cost_limit for {task}: "
                    f"put one in its matrix or in [tasks.{task}]"
                )
            parameters["cost_limit"] = limit
        expanded.append(parameters)
    return expanded


def job_directory(grid_name: str, parameters: Mapping[str, Any]) -> str:
    """``<grid>/<task>/<name>``: the name joins the other parameters, ``algo`` as itself, ``cost_limit``
    as ``d25``, ``seed`` as ``s0`` and any other key as ``<key><value>`` (``job`` when there are none)."""
    parts = []
    named_first = [key for key in ("algo", "cost_limit", "seed") if key in parameters]
    for key in (*named_first, *(key for key in parameters if key not in named_first)):
        value = parameters[key]
        if key == "task":
            continue
        text = f"{value:g}" if isinstance(value, float) else str(value)
        prefix = {"algo": "", "cost_limit": "d", "seed": "s"}.get(key, key.replace("_", "-"))
        parts.append(f"{prefix}{text}")
    return f"{grid_name}/{parameters['task']}/{'-'.join(parts) or 'job'}"


def _format_option(value: Any, parameters: Mapping[str, Any], where: str) -> Any:
    """An option value with ``{name}`` placeholders filled from the job's parameters and its task's table; a
    value that is one placeholder alone keeps the parameter's type."""
    if isinstance(value, str) and "{" in value:
        lone = re.fullmatch(r"\{(\w+)\}", value)
        if lone and lone.group(1) in parameters:
            return parameters[lone.group(1)]
        try:
            formatted = value.format(**parameters)
        except (KeyError, IndexError, ValueError) as error:
            raise CampaignError(f"{where}: option value {value!r} names an unknown parameter ({error})") from None
        return formatted
    if isinstance(value, list):
        return [_format_option(item, parameters, where) for item in value]
    return value


def _expand(grids: Mapping[str, Grid], tasks: Mapping[str, Mapping[str, Any]], path: Path) -> tuple[Job, ...]:
    parameters_of = {name: _job_parameters(grid, tasks, path) for name, grid in grids.items()}
    order = _grid_order(grids, path)
    jobs: list[Job] = []
    seen: set[str] = set()
    for name in order:
        grid = grids[name]
        for parameters in parameters_of[name]:
            where = f"{path}: [grids.{name}] job {parameters}"
            inputs = {
                role: _resolve_input(role, reference, parameters, parameters_of, grid, where)
                for role, reference in grid.inputs.items()
            }
            directory = job_directory(name, parameters)
            if directory in seen:
                raise CampaignError(f"{where}: two jobs share the directory {directory}")
            seen.add(directory)
            namespace = {**tasks.get(str(parameters["task"]), {}), **parameters}
            options = {key: _format_option(value, namespace, where) for key, value in grid.options.items()}
            jobs.append(Job(name, grid.command, tuple(parameters.items()), directory, options, inputs, grid.labels))
    return tuple(jobs)


def _grid_order(grids: Mapping[str, Grid], path: Path) -> list[str]:
    """Grid names, each after the grids it takes inputs from; a cycle is an error."""
    order: list[str] = []
    visiting: set[str] = set()

    def visit(name: str, trail: tuple[str, ...]) -> None:
        if name in order:
            return
        if name in visiting:
            cycle = (*trail[trail.index(name) :], name)
            raise CampaignError(f"{path}: grids need each other in a cycle: {' -> '.join(cycle)}")
        visiting.add(name)
        for reference in grids[name].inputs.values():
            if reference.grid not in grids:
                raise CampaignError(f"{path}: [grids.{name}] takes input from {reference.grid!r}, not a grid")
            visit(reference.grid, (*trail, name))
        visiting.discard(name)
        order.append(name)

    for name in grids:
        visit(name, ())
    return order


def _resolve_input(
    role: str,
    reference: InputReference,
    parameters: Mapping[str, Any],
    parameters_of: Mapping[str, list[dict[str, Any]]],
    grid: Grid,
    where: str,
) -> tuple[str, ...]:
    matches = []
    for candidate in parameters_of[reference.grid]:
        shared = set(candidate) & set(parameters) if reference.on is None else set(reference.on)
        shared -= set(reference.where)
        if any(key not in candidate or key not in parameters for key in shared):
            raise CampaignError(f"{where}: input {role} agrees on {sorted(shared)}, which not both jobs have")
        if all(candidate[key] == parameters[key] for key in shared) and all(
            candidate.get(key) == value for key, value in reference.where.items()
        ):
            matches.append(job_directory(reference.grid, candidate))
    if not matches:
        raise CampaignError(f"{where}: input {role} matches no job of grid {reference.grid!r}")
    if not grid.command.inputs[role] and len(matches) != 1:
        raise CampaignError(
            f"{where}: input {role} takes one job of grid {reference.grid!r}, {len(matches)} match: "
            f"{', '.join(matches)}; narrow it with {{grid = {reference.grid!r}, KEY = VALUE}}"
        )
    return tuple(matches)
