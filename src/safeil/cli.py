"""The ``safeil`` command line. Each command lives in a module of ``safeil.commands`` (named in
``safeil.commands._registry``) and exposes ``register(subparsers)``; this module only assembles them."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Collection, Sequence

from safeil._gl_backend import RenderingUnavailableError
from safeil.algos.interrupts import RunInterrupted, Stopped, stop_on_signals
from safeil.algos.run_lock import RunLockedError
from safeil.commands._arguments import HelpFormatter
from safeil.commands._registry import COMMANDS


def build_parser(commands: Collection[str] | None = None) -> argparse.ArgumentParser:
    """The ``safeil`` parser. ``commands`` names the subcommands to build in full (None: all of them); each
    other one is a stub with its summary line, enough for ``safeil --help`` and for the "invalid choice"
    error, so that answering those imports no command module (and no torch)."""
    parser = argparse.ArgumentParser(
        prog="safeil",
        description="Safe imitation learning with a prescribed safety constraint (LGAIL).",
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--debug", action="store_true", help="show the traceback of a failure (also: SAFEIL_DEBUG=1)")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for name, command in COMMANDS.items():
        if commands is None or name in commands:
            importlib.import_module(f"safeil.commands.{command.module}").register(subparsers)
        else:
            subparsers.add_parser(name, help=command.summary, add_help=False)
    return parser


def requested_command(argv: Sequence[str]) -> str | None:
    """The subcommand that ``argv`` runs: its first word that is not an option (``--debug`` takes no value)."""
    return next((word for word in argv if not word.startswith("-")), None)


def mujoco_import_problem() -> str | None:
    """Why MuJoCo cannot be imported here, in one line, or None. MuJoCo refuses to import at all when
    ``MUJOCO_GL`` names a backend it does not know, which would otherwise end every command in a traceback."""
    try:
        import mujoco  # noqa: F401
    except RuntimeError as error:
        return f"{error}; unset MUJOCO_GL to let safeil choose EGL or OSMesa, or set it to egl, osmesa or glfw"
    return None


def main(argv: Sequence[str] | None = None) -> int:
    from threadpoolctl import threadpool_limits

    words = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser([command] if (command := requested_command(words)) in COMMANDS else [])
    args = parser.parse_args(words)
    if args.debug or os.environ.get("SAFEIL_DEBUG") == "1":
        with threadpool_limits(limits=1, user_api="blas"):
            return int(args.handler(args) or 0)
    stop_on_signals()
    backend_problem = mujoco_import_problem()
    if backend_problem is not None:
        print(f"safeil {args.command}: error: {backend_problem}", file=sys.stderr)
        return 2
    try:
        # Our matrices are small (batches of tens of observations): multi-threaded BLAS only adds
        # overhead, and under load its spinning threads made rollouts 30x slower (measured).
        with threadpool_limits(limits=1, user_api="blas"):
            return int(args.handler(args) or 0)
    except (ValueError, FileNotFoundError, KeyError, RunLockedError, RenderingUnavailableError) as error:
        print(f"safeil {args.command}: error: {error}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"safeil {args.command}: error: out of memory; choose smaller sizes", file=sys.stderr)
        return 2
    except OSError as error:
        # Disk full, permission denied, a path that is a file where a directory is needed, ...
        where = f" ({error.filename})" if error.filename else ""
        print(f"safeil {args.command}: error: {error.strerror or error}{where}", file=sys.stderr)
        return 2
    except RunInterrupted as interrupted:
        print(f"safeil {args.command}: {interrupted}", file=sys.stderr)
        return 130
    except Stopped as stopped:
        print(
            f"safeil {args.command}: stopped by {stopped.signal_name} at once, before a checkpoint of this epoch; "
            "files written so far are intact (a run continues from its last checkpoint with --resume)",
            file=sys.stderr,
        )
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
