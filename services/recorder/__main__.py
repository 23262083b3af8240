"""The recorder service: ``python -m services.recorder OUT.mcap [--duration S] [--topics a,b]``.

Same arguments as ``cns record``; exit code 0 after a clean stop (SIGINT, SIGTERM or the duration), 2 on
bad arguments. ``--recover BROKEN.mcap`` is a tool, not the service: it runs ``cns record --recover``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from services.recorder import cli
from services.recorder.cli import add_record_arguments, record_config
from services.recorder.record import RecorderConfig, main


def parse(argv: Sequence[str] | None = None) -> RecorderConfig:
    """The service's settings from its command line."""
    p = argparse.ArgumentParser(
        prog="python -m services.recorder",
        description="Record every topic of the bus (schemas/topics.yaml) into an MCAP file until SIGINT/SIGTERM.",
    )
    add_record_arguments(p, recover=False)
    args = p.parse_args(argv)
    if not args.out:
        p.error("OUT.mcap is required")
    return record_config(args)


if __name__ == "__main__":
    args = sys.argv[1:]
    sys.exit(cli.main(["record", *args]) if "--recover" in args else main(parse(args)))
