"""``python -m services.high --policy PATH`` (a teacher or a student checkpoint: the file says which),
``--checkpoint PATH`` (teacher policy), ``--student PATH`` (depth-image student, with the camera) or
``--commander [--z ZX ZY] [--delta-m L H GP GC WY] [--keyboard]`` (no network).

Exit codes: 0 after SIGINT/SIGTERM (or q in keyboard teleop), 2 for bad arguments or a
missing/incompatible checkpoint (one line on stderr).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from services.bus.lifecycle import Stop, add_log_level, configure_logging
from services.cpg.morphology import MORPH_NAMES, N_MORPH
from services.high import commander, node, student_node
from services.learning.checkpoint import CheckpointError, read_checkpoint

HighModeConfig = node.HighConfig | student_node.StudentNodeConfig | commander.CommanderConfig
"""the settings of one of the three modes"""


def parse(argv: Sequence[str] | None = None) -> HighModeConfig:
    """The settings of the mode chosen on the command line (logging is configured here too)."""
    parser = argparse.ArgumentParser(
        prog="python -m services.high", description="high level: teacher policy, student or commander"
    )
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument(
        "--policy", type=Path, help="a teacher's or the student's checkpoint: its level (high, student) picks the mode"
    )
    mode.add_argument("--checkpoint", type=Path, help="teacher policy checkpoint of level high")
    mode.add_argument(
        "--student", type=Path, help="depth-image student checkpoint (reads the camera; run it with --noise student)"
    )
    mode.add_argument("--commander", action="store_true", help="no network: send --z and --delta-m (or keyboard)")
    parser.add_argument(
        "--z", type=float, nargs=2, metavar=("ZX", "ZY"), default=None, help="commander: skill z in the unit disk"
    )
    parser.add_argument(
        "--delta-m",
        type=float,
        nargs=N_MORPH,
        metavar=tuple(m.upper() for m in MORPH_NAMES),
        default=None,
        help="commander: δm_p sent with every decision, each in [-1, 1] (eq. (5); default 0 = keep the shape)",
    )
    parser.add_argument("--keyboard", action="store_true", help="commander: teleop from the keyboard (terminal only)")
    add_log_level(parser)
    args = parser.parse_args(argv)
    configure_logging(args.log_level)
    if args.policy is not None:
        try:
            level = read_checkpoint(args.policy)["level"]
        except CheckpointError as e:
            parser.exit(2, f"python -m services.high: {e}\n")
        if level not in ("high", "student"):
            why = f"a {level!r} policy, expected a teacher (high) or a student"
            parser.exit(2, f"python -m services.high: {args.policy}: {why}\n")
        args.student, args.checkpoint = (args.policy, None) if level == "student" else (None, args.policy)
    if args.checkpoint is not None or args.student is not None:
        if args.z is not None or args.delta_m is not None or args.keyboard:
            parser.error("--z, --delta-m and --keyboard belong to --commander")
        if args.student is not None:
            return student_node.StudentNodeConfig(student=args.student)
        return node.HighConfig(checkpoint=args.checkpoint)
    if args.keyboard and not sys.stdin.isatty():
        parser.error("--keyboard needs a terminal on stdin")
    try:
        return commander.CommanderConfig(
            z=(args.z[0], args.z[1]) if args.z is not None else commander.CommanderConfig.z,
            delta_m_p=tuple(args.delta_m) if args.delta_m is not None else commander.CommanderConfig.delta_m_p,
            keyboard=args.keyboard,
        )
    except ValueError as e:
        parser.error(str(e))


def main(cfg: HighModeConfig, stop: Stop | None = None) -> int:
    """The high level has three modes, each with its own ``main``: the config's type picks one."""
    if isinstance(cfg, commander.CommanderConfig):
        return commander.main(cfg, stop)
    if isinstance(cfg, student_node.StudentNodeConfig):
        return student_node.main(cfg, stop)
    return node.main(cfg, stop)


if __name__ == "__main__":
    sys.exit(main(parse()))
