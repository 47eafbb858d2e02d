"""The console that commands print their tables through."""

from __future__ import annotations

import sys
from typing import Any

from rich.console import Console

PIPED_WIDTH = 200
"""Columns of a console whose output is not a terminal (a pipe or a file), which has no width of its own."""


def output_console(**options: Any) -> Console:
    """A rich console on standard output; piped, it is :data:`PIPED_WIDTH` wide, so tables keep every column."""
    return Console(width=None if sys.stdout.isatty() else PIPED_WIDTH, **options)
