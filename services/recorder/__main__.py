"""The recorder service: ``python -m services.recorder OUT.mcap [--duration S] [--topics a,b]``.

Same arguments as ``cns record`` (``--recover BROKEN.mcap`` included); exit code 0 after a clean
stop (SIGINT, SIGTERM or the duration), 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from services.recorder.cli import add_record_arguments, run_record


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m services.recorder",
        description="Record every topic of the bus (schemas/topics.yaml) into an MCAP file until SIGINT/SIGTERM.",
    )
    add_record_arguments(p)
    return p


def run(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    return run_record(parser.parse_args(argv), parser)


if __name__ == "__main__":
    sys.exit(run())
