"""What the ``cns`` sub-command modules share for their stand-alone ``python -m`` entry points."""

from __future__ import annotations

import argparse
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


def standalone_main(
    prog: str, description: str, add_commands: Callable[[argparse._SubParsersAction], None], argv: Sequence[str] | None
) -> int:
    """Parse ``argv`` with the sub-commands that ``add_commands`` adds and run the chosen one's ``func``;
    a ``CliError`` is one line on stderr and exit code 2, Ctrl-C exit code 130."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    add_commands(sub)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except CliError as e:
        print(f"{prog} {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog} {args.command}: interrupted", file=sys.stderr)
        return 130
