"""``python -m services.mid --checkpoint PATH [--z ZX ZY] [--expect high]``: the mid-level service.

Exit codes: 0 after SIGINT/SIGTERM, 2 for bad arguments or a missing/incompatible checkpoint (one
line on stderr).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from services.bus.lifecycle import add_log_level, configure_logging
from services.mid.node import DEFAULT_Z, MidConfig, main


def parse(argv: Sequence[str] | None = None) -> MidConfig:
    """The service's settings from its command line (logging is configured here too)."""
    parser = argparse.ArgumentParser(prog="python -m services.mid", description="mid level: skill policy π(a|s, z)")
    parser.add_argument("--checkpoint", type=Path, required=True, help="policy checkpoint of level mid")
    parser.add_argument(
        "--z",
        type=float,
        nargs=2,
        metavar=("ZX", "ZY"),
        default=DEFAULT_Z,
        help=f"skill z until the high level sends one, in the unit disk (default {DEFAULT_Z[0]} {DEFAULT_Z[1]})",
    )
    parser.add_argument(
        "--expect", default="", help="comma-separated levels (high) to wait for before the first decision in lockstep"
    )
    add_log_level(parser)
    args = parser.parse_args(argv)
    configure_logging(args.log_level)
    try:
        return MidConfig(
            checkpoint=args.checkpoint,
            default_z=(args.z[0], args.z[1]),
            expect=tuple(x for x in args.expect.split(",") if x),
        )
    except ValueError as e:
        parser.error(str(e))


if __name__ == "__main__":
    sys.exit(main(parse()))
