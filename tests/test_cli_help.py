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


def commands_without_description(parser: argparse.ArgumentParser, path: str) -> list[str]:
    missing = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, subparser in action.choices.items():
                if not (subparser.description or "").strip():
                    missing.append(f"{path} {name}")
                missing += commands_without_description(subparser, f"{path} {name}")
    return missing


def test_every_command_has_a_description():
    assert commands_without_description(build_parser(), "safeil") == []


def test_the_description_checker_finds_a_command_without_one():
    parser = argparse.ArgumentParser()
    commands = parser.add_subparsers()
    commands.add_parser("described", description="does a thing")
    commands.add_parser("bare", help="only a help line")
    assert commands_without_description(parser, "x") == ["x bare"]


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


def test_envs_json_lists_every_task_with_its_sizes(capsys):
    from safeil.cli import main

    assert main(["envs", "--json"]) == 0
    import json

    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 27
    point_goal1 = next(row for row in rows if row["id"] == "PointGoal1-v0")
    # docs: PointGoal1 is [0:12] sensors, then goal, hazards and vases lidar (16 bins each).
    assert point_goal1["observation_size"] == 60 and point_goal1["action_size"] == 2
    assert point_goal1["lidar_blocks"] == ["goal", "hazards", "vases"] and point_goal1["cost_terms"] == ["cost_hazards"]


def test_envs_table_is_whole_when_piped():
    import subprocess
    import sys

    text = subprocess.run(
        [sys.executable, "-m", "safeil.cli", "envs"], capture_output=True, text=True, check=True
    ).stdout
    assert "cost_vases_contact, cost_vases_velocity" in text  # the widest cell, not cut to "…"
    assert "…" not in text


def test_the_registry_names_every_command_module_and_its_summary_is_the_commands_help():
    import pkgutil

    import safeil.commands
    from safeil.commands._registry import COMMANDS

    modules = {info.name for info in pkgutil.iter_modules(safeil.commands.__path__) if not info.name.startswith("_")}
    assert sorted(command.module for command in COMMANDS.values()) == sorted(modules)
    (subcommands,) = [action for action in build_parser()._actions if isinstance(action, argparse._SubParsersAction)]
    assert list(subcommands.choices) == list(COMMANDS)
    helps = {choice.dest: choice.help for choice in subcommands._choices_actions}
    assert helps == {name: command.summary for name, command in COMMANDS.items()}


# In a fresh interpreter: what `safeil ARGS` prints, its exit status, and which heavy libraries it imported.
_FRESH_CLI = """
import contextlib, io, json, sys
from safeil.cli import main
out, err = io.StringIO(), io.StringIO()
with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
    try:
        status = main(sys.argv[1:])
    except SystemExit as exit:
        status = exit.code
print(json.dumps({"status": status, "out": out.getvalue(), "err": err.getvalue(),
                  "imported": sorted(name for name in ("torch", "scipy", "ray") if name in sys.modules)}))
"""


def _fresh_cli(*arguments: str) -> dict:
    import json
    import subprocess
    import sys

    command = [sys.executable, "-c", _FRESH_CLI, *arguments]
    finished = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert finished.returncode == 0, finished.stderr
    return json.loads(finished.stdout)


def test_top_level_help_prints_the_full_parsers_help_without_importing_torch():
    answer = _fresh_cli("--help")
    assert answer["status"] == 0
    assert answer["imported"] == []
    assert answer["out"] == build_parser().format_help()


def test_a_mistyped_command_is_refused_with_every_choice_without_importing_torch():
    answer = _fresh_cli("--debug", "trian", "--steps", "5")
    assert answer["status"] == 2
    assert answer["imported"] == []
    assert "invalid choice: 'trian'" in answer["err"]
    from safeil.commands._registry import COMMANDS

    assert all(f"'{name}'" in answer["err"] for name in COMMANDS)


def test_a_command_after_a_global_option_gets_its_own_full_parser():
    answer = _fresh_cli("--debug", "eval", "--help")
    assert answer["status"] == 0
    assert "--episodes" in answer["out"] and "--stochastic" in answer["out"]


def test_every_commands_help_is_its_full_parsers_without_importing_torch():
    """Each command's options take their defaults from configs and constants that load without torch, Ray
    or (but for the tabular study's solver) SciPy (docs/performance.md, "Command start"); its help is the
    full parser's text."""
    from safeil.commands._registry import COMMANDS

    (subcommands,) = [action for action in build_parser()._actions if isinstance(action, argparse._SubParsersAction)]
    for command in [*COMMANDS, "expert train"]:
        answer = _fresh_cli(*command.split(), "--help")
        assert answer["status"] == 0, command
        assert answer["imported"] == ([] if command != "tabular" else ["scipy"]), command
        parser = subcommands.choices[command.split()[0]]
        if " " in command:
            (nested,) = [action for action in parser._actions if isinstance(action, argparse._SubParsersAction)]
            parser = nested.choices[command.split()[1]]
        assert answer["out"] == parser.format_help(), command
