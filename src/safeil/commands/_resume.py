"""``--resume`` continues a run as it was recorded: options given with it that differ from the record
are refused, listing each difference, except ``--steps``, which may extend the run."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path
from typing import Any


def remember_defaults(parser: argparse.ArgumentParser) -> None:
    """Record the parser's option defaults on the parsed namespace (as ``option_defaults``), so that the
    handler can tell the options a user gave from those left out."""
    parser.set_defaults(option_defaults={action.dest: action.default for action in parser._actions})


def given_options(args: argparse.Namespace) -> dict[str, Any]:
    """The options of ``args`` that differ from their defaults (see :func:`remember_defaults`)."""
    defaults: Mapping[str, Any] = args.option_defaults
    return {name: value for name, value in vars(args).items() if name in defaults and value != defaults[name]}


def refuse_changed_options(given: Mapping[str, Any], recorded: Mapping[str, Any], out: Path) -> None:
    """Raise ``ValueError`` listing each given option whose value differs from the run's record."""
    differences = [
        f"--{name.replace('_', '-')} {given[name]} (recorded: {recorded[name]})"
        for name in recorded
        if name in given and _normalised(given[name]) != _normalised(recorded[name])
    ]
    if differences:
        raise ValueError(
            f"--resume: {out} was recorded with other options: {'; '.join(differences)}; leave them out to "
            "continue the run as recorded, or start a new run with another --out"
        )


def _normalised(value: Any) -> Any:
    if isinstance(value, list | tuple):
        return tuple(_normalised(item) for item in value)
    if isinstance(value, Path):
        return str(value.resolve())
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    return value


def extended_steps(given: Mapping[str, Any], total_steps: int, completed_steps: int) -> int:
    """``--steps`` given on resume: the new total, which may not fall below the steps already run."""
    steps = int(given.get("steps", total_steps))
    if steps < completed_steps:
        raise ValueError(f"--resume --steps {steps}: the run has already run {completed_steps} steps")
    return steps
