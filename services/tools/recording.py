"""One topic of a recording, for the plots of ``cns plot`` (morph, skill): messages per robot, the robot to draw,
and the sub-command around a plot function. Errors are ``RecordingError``: one line, exit code 2."""

from __future__ import annotations

import argparse
import struct
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from google.protobuf.message import Message

M = TypeVar("M", bound=Message)


class RecordingError(ValueError):
    """A recording that cannot be plotted; one line."""


def robot_of(topic: str) -> str:
    """The robot chunk of a key ``cns/<robot>/...``."""
    parts = topic.split("/")
    return parts[1] if len(parts) >= 4 and parts[0] == "cns" else topic


def read_topic(path: str | Path, topic: str, key_suffix: str, cls: type[M], hint: str) -> dict[str, list[M]]:
    """Every decodable message of one table topic (``cns.topic`` metadata, else the key's suffix), per robot, in
    file order. An undecodable payload is skipped, as the recorder skips it; ``hint`` ends the error of a
    recording without any."""
    from google.protobuf.message import DecodeError
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such recording file")

    def wanted(channel: object) -> bool:
        meta = getattr(channel, "metadata", {}) or {}
        return meta.get("cns.topic") == topic or str(getattr(channel, "topic", "")).endswith(key_suffix)

    out: dict[str, list[M]] = {}
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()  # None without an index (a recovered file): read it all
            topics = None if summary is None else [c.topic for c in summary.channels.values() if wanted(c)]
            for _schema, channel, message in reader.iter_messages(topics=topics):
                if not wanted(channel):
                    continue
                try:
                    out.setdefault(robot_of(channel.topic), []).append(cls.FromString(message.data))
                except DecodeError:
                    continue
    except (McapError, OSError, ValueError, EOFError, struct.error) as e:  # mcap raises struct.error on short files
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise RecordingError(f"{path}: not a readable MCAP recording ({first})") from e
    if not any(out.values()):
        raise RecordingError(f"{path}: no {topic} messages ({hint})")
    return out


def pick_robot(by_robot: dict[str, list[M]], path: str | Path, topic: str, robot: str | None) -> tuple[str, list[M]]:
    """``robot`` (or the only robot there is) and its messages."""
    if robot is None:
        if len(by_robot) > 1:
            raise RecordingError(f"{path}: {topic} of several robots {sorted(by_robot)}; choose one with --robot")
        robot = next(iter(by_robot))
    if robot not in by_robot:
        raise RecordingError(f"{path}: no {topic} of robot {robot!r} (has {sorted(by_robot)})")
    return robot, by_robot[robot]


def add_plot_command(
    subparsers: argparse._SubParsersAction,
    name: str,
    plot: Callable[[Path, Path, str | None], Path],
    help: str,
    description: str,
) -> None:
    """``cns plot NAME RECORDING [--out NAME.png] [--robot R]``: prints the PNG's path, or one error line (2)."""

    def run(args: argparse.Namespace) -> int:
        try:
            out = plot(args.recording, args.out, args.robot)
        except (RecordingError, OSError) as e:
            print(f"cns plot {name}: error: {e}", file=sys.stderr)
            return 2
        print(out)
        return 0

    p = subparsers.add_parser(name, help=help, description=description)
    p.add_argument("recording", type=Path, help="an MCAP file written by the recorder")
    p.add_argument("--out", type=Path, default=Path(f"{name}.png"), help=f"output PNG (default {name}.png)")
    p.add_argument("--robot", default=None, help="robot name when the recording holds several")
    p.set_defaults(func=run)
