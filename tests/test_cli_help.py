"""Every option of every ``safeil`` command explains itself in ``--help``."""

from __future__ import annotations

import argparse

from safeil.cli import build_parser


def options_without_help(parser: argparse.ArgumentParser, path: str) -> list[str]:
    missing = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, subparser in action.choices.items():
                missing += options_without_help(subparser, f"{path} {name}")
        elif not isinstance(action, argparse._HelpAction) and not action.help:
            missing.append(f"{path} {'/'.join(action.option_strings) or action.dest}")
    return missing


def test_every_option_of_every_command_has_help():
    assert options_without_help(build_parser(), "safeil") == []


def test_the_checker_finds_an_option_without_help():
    parser = argparse.ArgumentParser()
    parser.add_subparsers().add_parser("sub").add_argument("--silent")
    assert options_without_help(parser, "x") == ["x sub --silent"]
