"""The recorder service: ``python -m services.recorder OUT.mcap [--duration S] [--topics a,b]``.

The recording arguments of ``cns record`` (its ``--recover`` is a tool, not the service: use
``cns record --recover``); exit code 0 after a clean stop (SIGINT, SIGTERM or the duration), 2 on
bad arguments.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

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
    sys.exit(main(parse()))
