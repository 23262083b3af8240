"""``cns record`` and ``cns replay``: argument parsing for the recorder, replay and recovery.

The main ``cns`` parser calls ``add_commands(subparsers)``; ``python -m services.recorder`` uses
``add_record_arguments``. Errors (unknown topic, missing or unreadable file, a live sim) are one line
on stderr and exit code 2; the handlers print them themselves, so they behave the same whichever
module runs as ``__main__``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from services.bus.config import BusConfig
from services.clitools import port_number, positive_float, standalone_main

if TYPE_CHECKING:
    from services.recorder.record import RecorderConfig


def _names(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError("expected comma-separated topic names")
    return names


def _bus(args: argparse.Namespace) -> BusConfig:
    bus = BusConfig.from_env()
    return replace(bus, robot=args.robot) if args.robot else bus


def _error(command: str, message: str) -> int:
    print(f"cns {command}: error: {message}", file=sys.stderr)
    return 2


# -- record --------------------------------------------------------------------------------------------
def add_record_arguments(p: argparse.ArgumentParser, recover: bool = True) -> None:
    """Arguments of ``cns record`` (and, without ``recover``, of ``python -m services.recorder``)."""
    p.add_argument("out", nargs="?", metavar="OUT.mcap", help="output file, or a directory for a timestamped file")
    p.add_argument("--duration", type=positive_float, metavar="S", help="stop after S seconds (default: Ctrl-C)")
    p.add_argument("--topics", type=_names, metavar="A,B", help="topic names to record (default: all of the table)")
    p.add_argument("--robot", help="robot name in the keys (default: $CNS_ROBOT or phage)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    p.add_argument(
        "--foxglove",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="write Foxglove's well-known types beside ours: the robot and world in 3D, depth as RawImage, joint "
        "states, service logs (default on; docs/foxglove.md)",
    )
    p.add_argument(
        "--unchunked",
        action="store_true",
        help="write every message to the OS as it arrives (no chunks, no compression): a SIGKILL loses only the "
        "messages in flight, at the cost of a larger file (cns soak)",
    )
    if not recover:
        return
    p.add_argument(
        "--recover",
        metavar="BROKEN.mcap",
        help="instead of recording: copy the readable part of a killed recorder's file into a valid one",
    )
    p.add_argument(
        "-o", "--output", metavar="FIXED.mcap", help="with --recover: output (default BROKEN.recovered.mcap)"
    )


def run_record(args: argparse.Namespace, parser: argparse.ArgumentParser | None = None) -> int:
    """Handler of ``cns record``: recover, or run the recorder service."""
    from services.recorder.record import RecorderError, main, recover

    if args.recover:
        if args.out:
            return _error("record", "give either OUT.mcap or --recover BROKEN.mcap, not both")
        try:
            result = recover(Path(args.recover), Path(args.output) if args.output else None, args.overwrite)
        except RecorderError as e:
            return _error("record", str(e))
        print(result.format())
        return 0
    if not args.out:
        return _error("record", "OUT.mcap is required (or --recover BROKEN.mcap)")
    if args.output:
        return _error("record", "-o/--output goes with --recover")
    return main(record_config(args))


def record_config(args: argparse.Namespace) -> RecorderConfig:
    """The recorder service's settings from the arguments of ``add_record_arguments`` (``out`` given)."""
    from services.recorder.record import RecorderConfig  # deferred: mcap and zenoh load here

    return RecorderConfig(
        out=Path(args.out),
        duration_s=args.duration,
        topics=args.topics or (),
        overwrite=args.overwrite,
        unchunked=args.unchunked,
        foxglove=args.foxglove,
        bus=_bus(args),
    )


# -- replay --------------------------------------------------------------------------------------------
def add_replay_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``cns replay``."""
    p.add_argument("path", metavar="IN.mcap", help="a recording (cns record)")
    p.add_argument("--rate", type=positive_float, default=1.0, help="speed factor (default 1.0: recorded timing)")
    p.add_argument("--loop", action="store_true", help="start again at the end, until Ctrl-C")
    p.add_argument("--topics", type=_names, metavar="A,B", help="topic names to replay (default: every channel)")
    p.add_argument("--force", action="store_true", help="replay even while a live sim is on the bus")
    p.add_argument(
        "--foxglove",
        type=port_number,
        nargs="?",
        const=8765,
        metavar="PORT",
        help="also serve the replay live to Foxglove on ws://127.0.0.1:PORT (default 8765), in the recorded world",
    )


def run_replay(args: argparse.Namespace) -> int:
    """Handler of ``cns replay``."""
    from services.recorder.replay import ReplayConfig, main

    cfg = ReplayConfig(
        path=Path(args.path),
        rate=args.rate,
        loop=args.loop,
        topics=args.topics or (),
        force=args.force,
        foxglove_port=args.foxglove,
    )
    return main(cfg)


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``record`` and ``replay`` to the ``cns`` sub-commands (each sets ``func``)."""
    r = subparsers.add_parser(
        "record",
        help="record the bus into an MCAP file (protobuf schemas: Foxglove shows every channel)",
        description="Record every topic of schemas/topics.yaml (or --topics) into MCAP until Ctrl-C, SIGTERM or "
        "--duration; prints messages per key and the file size. With --recover: repair the file of a killed "
        "recorder.",
    )
    add_record_arguments(r)
    r.set_defaults(func=run_record)
    p = subparsers.add_parser(
        "replay",
        help="play an MCAP recording back on the bus with its timing",
        description="Republish the recorded payloads on their recorded keys, spaced as recorded (divided by --rate). "
        "Refuses while a live sim is on the bus unless --force.",
    )
    add_replay_arguments(p)
    p.set_defaults(func=run_replay)


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry point with the commands of ``add_commands``."""
    return standalone_main("cns", "Record and replay the cns bus.", add_commands, argv)


if __name__ == "__main__":
    sys.exit(main())
