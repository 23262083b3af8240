"""``cns soak``: argument parsing; the soak itself is ``services.soak.soak`` (docs/soak.md)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from services.clitools import CliError, positive_float

DESCRIPTION = (
    "Start the stack on plain flat ground (services/launcher/soak.yaml: sim, cpg, mid, the commander as high, camera "
    "and an --unchunked recorder, on a private bus), then for --minutes inject faults one at a time through the "
    "launcher: exponential waits (mean --mean-gap seconds), a service uniform among cpg, mid, high, camera and "
    "recorder, a kind uniform among SIGKILL, SIGSTOP + SIGCONT after a pause uniform in --pause, and restart; none in "
    "the last 10 s. Then check that every service is healthy again, that the robot never fell, and that every "
    "recorder file (a killed one through cns record --recover) holds every message sent while that recorder was up "
    "(per-publisher sequence numbers in the header; sent within 0.5 s of a kill or stop: in flight, within 0.5 s of "
    "a start or SIGCONT: settling; both counted, not lost). Progress on stderr; exit code 1 when the robot fell, a "
    "service did not come back or a message was lost."
)


def _pause(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LOW,HIGH seconds, got {text!r}") from None
    if not 0 < lo <= hi:
        raise argparse.ArgumentTypeError(f"expected 0 < LOW <= HIGH, got {text!r}")
    return lo, hi


def cmd_soak(args: argparse.Namespace) -> int:
    from services.soak.soak import SoakConfig, SoakError, soak

    try:
        cfg = SoakConfig(
            minutes=args.minutes,
            seed=args.seed,
            mean_gap_s=args.mean_gap,
            pause_s=args.pause,
            out=Path(args.out) if args.out else None,
        )
        result = soak(cfg)
    except (ValueError, SoakError) as e:
        raise CliError(str(e)) from None
    report = result.to_json()
    if args.json:
        print(json.dumps(report), flush=True)
    else:
        width = max(len(k) for k in report)
        for k, v in report.items():
            print(f"{k:<{width}}  {json.dumps(v) if isinstance(v, dict | list) else v}")
    return result.exit_code


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``soak`` to the ``cns`` sub-commands."""
    p = subparsers.add_parser(
        "soak", help="the stack hurt at random (kill, stop, restart) for minutes, then checked", description=DESCRIPTION
    )
    p.add_argument("--minutes", type=positive_float, default=2.0, help="length of the fault phase [min] (default 2)")
    p.add_argument("--seed", type=int, default=0, help="seed of the fault schedule (default 0)")
    p.add_argument("--mean-gap", type=positive_float, default=8.0, metavar="S", help="mean wait between faults [s]")
    p.add_argument("--pause", type=_pause, default=(0.5, 3.0), metavar="LOW,HIGH", help="SIGSTOP pause range [s]")
    p.add_argument("--out", metavar="DIR", help="the soak's folder (default runs/soak-<time>)")
    p.add_argument("--json", action="store_true", help="print one JSON object (progress stays on stderr)")
    p.set_defaults(func=cmd_soak)
