"""The value checks that configs and command-line options share, so that a bad value gets one message
whichever entry point receives it: ``NAME must be EXPECTED, got VALUE`` from a config (the Python API),
``argument --NAME: must be EXPECTED, got VALUE`` from a command.

The configs validate themselves (``__post_init__``); the commands' ``type=`` converters
(``safeil.commands._arguments``) apply the same checks while parsing, so that a bad option fails before
any data is built or any environment starts."""

from __future__ import annotations

import math

MAX_SEED = 2**32 - 1
"""The largest seed: numpy's legacy seeding, which every environment's layout stream uses, takes 32 bits."""

SEED = f"an integer in [0, {MAX_SEED}]"
POSITIVE_INTEGER = "an integer >= 1"
NON_NEGATIVE_INTEGER = "an integer >= 0"
NON_NEGATIVE_FINITE = "finite and >= 0"
FINITE = "a finite number"


def _is_integer(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


ACCEPTS = {
    SEED: lambda value: _is_integer(value) and 0 <= value <= MAX_SEED,
    POSITIVE_INTEGER: lambda value: _is_integer(value) and value >= 1,
    NON_NEGATIVE_INTEGER: lambda value: _is_integer(value) and value >= 0,
    NON_NEGATIVE_FINITE: lambda value: _is_number(value) and math.isfinite(value) and value >= 0,
    FINITE: lambda value: _is_number(value) and math.isfinite(value),
}
"""Each expectation's test."""


def problem(expected: str, value: object) -> str | None:
    """``must be EXPECTED, got VALUE`` when ``value`` fails ``expected`` (one of ``ACCEPTS``), else None."""
    return None if ACCEPTS[expected](value) else f"must be {expected}, got {value!r}"


def check(name: str, expected: str, value: object) -> None:
    """Raise ``ValueError("NAME must be EXPECTED, got VALUE")`` when ``value`` fails ``expected``."""
    message = problem(expected, value)
    if message is not None:
        raise ValueError(f"{name} {message}")
