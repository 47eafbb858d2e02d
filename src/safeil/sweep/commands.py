"""The safeil commands a campaign job may run, and what each one reads, writes and records.

A job runs exactly the command line a user would type (``safeil expert train ...``, ``safeil train ...``),
in a subprocess whose working directory is the campaign's runs root, so every path it records is relative
to that root. What it leaves there is its *product*:

- ``run``: a training run directory (``expert train``, ``train``), resumed from its checkpoint when partial;
- ``dataset``: ``dataset.h5`` in the job's directory (``data build``, ``collect``, ``select``, ``merge``);
- ``evaluation``: ``evaluation.json`` in the job's directory, the ``--json`` output of ``safeil eval``.

Its *record* is the small part copied to the records root when it finishes (``RECORD_FILES``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from safeil.algos.runs import (
    BEHAVIOR_CLONING_FILE,
    CONFIG_FILE,
    DELIVERY_FILE,
    EVALUATION_FILE,
    IMITATION_CONFIG_FILE,
    PROGRESS_FILE,
)

DATASET_FILE = "dataset.h5"
DATASET_RECORD_FILE = "dataset.json"
POLICY_FILE = "policy.pt"
RECIPE_FILE = "recipe.json"
JOB_FILE = "job.json"
LOG_FILE = "job.log"
CARRY_FILE = "carry.json"
"""A carry's manifest: the job, the steps its run reached and the SHA-256 of each carried file."""
RUN_PRODUCT, DATASET_PRODUCT, EVALUATION_PRODUCT = "run", "dataset", "evaluation"
"""What a command leaves (``CommandSpec.product``): a run directory, a dataset or an evaluation."""


@dataclass(frozen=True)
class CommandSpec:
    """One command a job can run.

    Attributes:
        name: as written in a campaign (``"expert train"``).
        words: the ``safeil`` subcommand words.
        inputs: input role -> whether it takes several jobs (True) or exactly one (False).
        input_options: input role -> the option that receives its paths (``""``: positional arguments).
        product: ``RUN_PRODUCT``, ``DATASET_PRODUCT`` or ``EVALUATION_PRODUCT``.
        takes_cost_limit: the job passes ``--cost-limit`` (from its matrix or its task's table).
        takes_env: the job passes its task as ``--env``.
        record_files: files of the run directory copied into the record (``?`` marks optional ones).
        passes_parameters: the job's matrix values become options of its command line; an evaluation's
            matrix only picks the runs it evaluates, and its options are its own.
        optional_inputs: roles a grid may leave out (the command then uses its own default: ``train``
            without ``data`` trains on the shipped mixture of its task).
        carried: a stopped run may be carried to another machine (``safeil.sweep.carry``): its resume
            needs nothing outside its run directory. ``train`` reads a dataset, which a rebuild on another
            machine may change (docs/sweep.md), so its runs are resumed only where they ran.
    """

    name: str
    words: tuple[str, ...]
    inputs: Mapping[str, bool]
    input_options: Mapping[str, str]
    product: str
    takes_cost_limit: bool
    takes_env: bool
    record_files: tuple[str, ...] = ()
    passes_parameters: bool = True
    optional_inputs: tuple[str, ...] = ()
    carried: bool = False


COMMANDS: dict[str, CommandSpec] = {
    spec.name: spec
    for spec in (
        CommandSpec(
            "expert train", ("expert", "train"), {}, {}, RUN_PRODUCT, takes_cost_limit=True, takes_env=True,
            record_files=(CONFIG_FILE, PROGRESS_FILE), carried=True,
        ),
        CommandSpec(
            "train", ("train",), {"data": False}, {"data": "--data"}, RUN_PRODUCT, takes_cost_limit=True,
            takes_env=True,
            record_files=(CONFIG_FILE, IMITATION_CONFIG_FILE, PROGRESS_FILE, EVALUATION_FILE,
                          BEHAVIOR_CLONING_FILE + "?", DELIVERY_FILE + "?"),
            optional_inputs=("data",),
        ),
        CommandSpec(
            "data build", ("data", "build-recipe"), {"experts": True}, {}, DATASET_PRODUCT, takes_cost_limit=True,
            takes_env=False,
        ),
        CommandSpec(
            "data collect", ("data", "collect"), {"expert": False}, {"expert": "--expert"}, DATASET_PRODUCT,
            takes_cost_limit=False, takes_env=True,
        ),
        CommandSpec(
            "data select", ("data", "select"), {"dataset": False}, {"dataset": ""}, DATASET_PRODUCT,
            takes_cost_limit=False, takes_env=False,
        ),
        CommandSpec(
            "data merge", ("data", "merge"), {"datasets": True}, {"datasets": ""}, DATASET_PRODUCT,
            takes_cost_limit=False, takes_env=False,
        ),
        CommandSpec(
            "eval", ("eval",), {"run": False}, {"run": ""}, "evaluation", takes_cost_limit=False, takes_env=False,
            passes_parameters=False,
        ),
    )
}  # fmt: skip
"""Every command a campaign may name."""
