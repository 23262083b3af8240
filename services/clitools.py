"""What the ``cns`` sub-command modules share for their stand-alone ``python -m`` entry points."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence


class CliError(Exception):
    """A user-facing error: printed as one line, exit code 2."""


def standalone_main(
    prog: str, description: str, add_commands: Callable[[argparse._SubParsersAction], None], argv: Sequence[str] | None
) -> int:
    """Parse ``argv`` with the sub-commands that ``add_commands`` adds and run the chosen one's ``func``."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    add_commands(sub)
    args = parser.parse_args(argv)
    return int(args.func(args))
