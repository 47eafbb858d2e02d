"""argparse ``type=`` converters shared by the commands; each names the bad value it rejects."""

from __future__ import annotations

import argparse
import math
from typing import Any

from safeil.checks import FINITE, NON_NEGATIVE_FINITE, NON_NEGATIVE_INTEGER, POSITIVE_INTEGER, SEED, problem


def _parse(text: str, kind: type) -> float:
    try:
        return kind(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(
            f"must be {'an integer' if kind is int else 'a number'}, got {text!r}"
        ) from error


def _checked(text: str, kind: type, expected: str) -> Any:
    """``text`` parsed as ``kind`` and checked against ``expected`` (``safeil.checks``): the message a
    config gives for the same value."""
    value = _parse(text, kind)
    message = problem(expected, value)
    if message is not None:
        raise argparse.ArgumentTypeError(message)
    return value


def positive_int(text: str) -> int:
    """An integer >= 1."""
    return _checked(text, int, POSITIVE_INTEGER)


def non_negative_int(text: str) -> int:
    """An integer >= 0."""
    return _checked(text, int, NON_NEGATIVE_INTEGER)


def seed(text: str) -> int:
    """A seed: an integer in [0, 2**32 - 1]."""
    return _checked(text, int, SEED)


def finite_float(text: str) -> float:
    """Any finite number."""
    return _checked(text, float, FINITE)


def non_negative_float(text: str) -> float:
    """A finite number >= 0 (cost limits, label limits)."""
    return _checked(text, float, NON_NEGATIVE_FINITE)


def step_count(text: str) -> int:
    """A positive whole number of steps; accepts ``1e7`` as well as ``10000000``."""
    value = _parse(text, float)
    if not math.isfinite(value) or value < 1 or value != int(value):
        raise argparse.ArgumentTypeError(f"must be a whole number of steps >= 1 (1e7 is accepted), got {text!r}")
    return int(value)


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """argparse's defaults in the help, except ``None``: an option without a default says in its own
    help what happens when it is left out, and "(default: None)" would only contradict that."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None:
            return action.help
        return super()._get_help_string(action)
