"""``python -m services.high --checkpoint PATH`` (teacher policy) or ``--commander [--z ZX ZY]
[--delta-m L H GP GC WY] [--keyboard]`` (no network).

Exit codes: 0 after SIGINT/SIGTERM (or q in keyboard teleop), 2 for bad arguments or a
missing/incompatible checkpoint (one line on stderr).
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from services.bus.config import BusConfig
from services.cpg.morphology import MORPH_NAMES, N_MORPH
from services.high import commander, node
from services.learning.checkpoint import CheckpointError


def parse_args(argv: Sequence[str] | None = None) -> node.HighConfig | commander.CommanderConfig:
    parser = argparse.ArgumentParser(
        prog="python -m services.high", description="high level: teacher policy or commander"
    )
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--checkpoint", type=Path, help="teacher policy checkpoint of level high")
    mode.add_argument("--commander", action="store_true", help="no network: send --z and --delta-m (or keyboard)")
    defaults = commander.CommanderConfig.__dataclass_fields__
    parser.add_argument(
        "--z", type=float, nargs=2, metavar=("ZX", "ZY"), default=None, help="commander: skill z in the unit disk"
    )
    parser.add_argument(
        "--delta-m",
        type=float,
        nargs=N_MORPH,
        metavar=tuple(m.upper() for m in MORPH_NAMES),
        default=None,
        help="commander: δm_p sent with every decision, each in [-1, 1] (eq. 5; default 0 = keep the shape)",
    )
    parser.add_argument("--keyboard", action="store_true", help="commander: teleop from the keyboard (terminal only)")
    parser.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    args = parser.parse_args(argv)
    logging.basicConfig(level=args.log_level, format="%(levelname)s %(name)s: %(message)s")
    bus = BusConfig.from_env()
    if args.checkpoint is not None:
        if args.z is not None or args.delta_m is not None or args.keyboard:
            parser.error("--z, --delta-m and --keyboard belong to --commander")
        return node.HighConfig(checkpoint=args.checkpoint, bus=bus)
    if args.keyboard and not sys.stdin.isatty():
        parser.error("--keyboard needs a terminal on stdin")
    try:
        return commander.CommanderConfig(
            z=tuple(args.z) if args.z is not None else defaults["z"].default,
            delta_m_p=tuple(args.delta_m) if args.delta_m is not None else defaults["delta_m_p"].default,
            keyboard=args.keyboard,
            bus=bus,
        )
    except ValueError as e:
        parser.error(str(e))


def run(argv: Sequence[str] | None = None) -> int:
    cfg = parse_args(argv)
    try:
        if isinstance(cfg, node.HighConfig):
            node.main(cfg)
        else:
            commander.main(cfg)
    except CheckpointError as e:
        print(f"high: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(run())
