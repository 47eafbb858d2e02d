"""Command-line options generated from a frozen dataclass config: one option per field, its
docstring as the help text, its default as the default (the style guide's CleanRL pattern)."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import textwrap
from typing import Any, TypeVar

Config = TypeVar("Config")

_SCALARS: dict[str, type] = {"int": int, "float": float, "str": str}


def field_docstrings(cls: type) -> dict[str, str]:
    """The string literal that follows each annotated field in the class body."""
    body = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0]
    assert isinstance(body, ast.ClassDef)
    docstrings: dict[str, str] = {}
    statements = body.body
    for statement, following in zip(statements, statements[1:], strict=False):
        if (
            isinstance(statement, ast.AnnAssign)
            and isinstance(statement.target, ast.Name)
            and isinstance(following, ast.Expr)
            and isinstance(following.value, ast.Constant)
            and isinstance(following.value.value, str)
        ):
            docstrings[statement.target.id] = " ".join(following.value.value.split())
    return docstrings


def add_config_arguments(parser: argparse.ArgumentParser, cls: type) -> None:
    """Add ``--field-name`` for every int/float/str/bool or tuple-of-numbers field of ``cls``."""
    docstrings = field_docstrings(cls)
    defaults = cls()
    for field in dataclasses.fields(cls):
        annotation = str(field.type).replace(" ", "")
        default = getattr(defaults, field.name)
        option = "--" + field.name.replace("_", "-")
        help_text = docstrings.get(field.name, field.name)
        if annotation in _SCALARS:
            parser.add_argument(option, type=_SCALARS[annotation], default=default, help=help_text)
        elif annotation == "bool":
            parser.add_argument(option, action=argparse.BooleanOptionalAction, default=default, help=help_text)
        elif annotation in ("tuple[int,...]", "tuple[float,...]"):
            kind = int if annotation.startswith("tuple[int") else float
            parser.add_argument(option, type=kind, nargs="+", default=list(default), help=help_text)
        else:
            raise TypeError(f"{cls.__name__}.{field.name}: no command-line form for type {field.type!r}")


def config_from_arguments(cls: type[Config], args: argparse.Namespace) -> Config:
    """The config built from the parsed options of :func:`add_config_arguments` (validated by the class)."""
    values: dict[str, Any] = {}
    for field in dataclasses.fields(cls):  # type: ignore[arg-type]
        value = getattr(args, field.name)
        values[field.name] = tuple(value) if isinstance(value, list) else value
    return cls(**values)
