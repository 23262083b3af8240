"""What the ``cns`` sub-command modules share for their stand-alone ``python -m`` entry points."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence


class CliError(Exception):
    """A user-facing error: printed as one line, exit code 2."""


def positive_float(text: str) -> float:
    """argparse ``type`` of a number > 0 (a duration, a scale); a readable error otherwise."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid number {text!r}") from None
    if not v > 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {v:g}")
    return v


def port_number(text: str) -> int:
    """argparse ``type`` of a TCP port (1..65535); a readable error otherwise."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{port} is not a port number (1..65535)")
    return port


def dispatch(prog: str, parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> int:
    """Parse ``argv`` and run the chosen command's ``func``; returns the exit code: argparse's for ``--help`` or a
    usage error (already printed), 2 for a ``CliError`` (one line on stderr), 130 for Ctrl-C, 0 when the reader
    of stdout left (``cns ... | head``)."""
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else int(e.code is not None)
    try:
        return int(args.func(args))
    except CliError as e:
        print(f"{prog} {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog} {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader left; not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


def standalone_main(
    prog: str, description: str, add_commands: Callable[[argparse._SubParsersAction], None], argv: Sequence[str] | None
) -> int:
    """``dispatch`` over a parser with the sub-commands that ``add_commands`` adds."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    add_commands(sub)
    return dispatch(prog, parser, argv)
