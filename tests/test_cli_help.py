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


def test_help_shows_defaults_except_none():
    from safeil.commands._arguments import HelpFormatter

    parser = argparse.ArgumentParser(prog="x", formatter_class=HelpFormatter)
    parser.add_argument("--steps", type=int, default=5, help="how many")
    parser.add_argument("--data", default=None, help="the file; default: the shipped one")
    text = " ".join(parser.format_help().split())
    assert "how many (default: 5)" in text
    assert "the file; default: the shipped one" in text and "None" not in text


def test_no_command_help_prints_a_none_default():
    parser = build_parser()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, subparser in action.choices.items():
                assert "(default: None)" not in subparser.format_help(), name
