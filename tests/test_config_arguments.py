"""Command-line options generated from a frozen dataclass config."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import pytest

from safeil.commands._config_arguments import add_config_arguments, config_from_arguments


@dataclass(frozen=True)
class Example:
    rate: float = 0.5
    """How fast."""
    sizes: tuple[int, ...] = (2, 3)
    """Layer widths."""
    name: str = "x"
    """A name."""
    enabled: bool = True
    """Whether on."""

    def __post_init__(self) -> None:
        if self.rate <= 0:
            raise ValueError(f"rate must be > 0, got {self.rate}")


def parser() -> argparse.ArgumentParser:
    result = argparse.ArgumentParser()
    add_config_arguments(result, Example)
    return result


def test_defaults_and_docstrings_become_options() -> None:
    assert config_from_arguments(Example, parser().parse_args([])) == Example()
    helps = {action.dest: action.help for action in parser()._actions}
    assert helps["rate"] == "How fast." and helps["sizes"] == "Layer widths."


def test_values_are_parsed_and_validated_by_the_config() -> None:
    args = parser().parse_args(["--rate", "2", "--sizes", "4", "5", "6", "--name", "y", "--no-enabled"])
    assert config_from_arguments(Example, args) == Example(rate=2.0, sizes=(4, 5, 6), name="y", enabled=False)
    with pytest.raises(ValueError, match="rate must be > 0, got -1.0"):
        config_from_arguments(Example, parser().parse_args(["--rate", "-1"]))
