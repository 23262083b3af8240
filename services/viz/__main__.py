"""The foxglove service: ``python -m services.viz [--port 8765] [--host 127.0.0.1]`` (``cns up --foxglove``)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from services.bus.config import BusConfig
from services.clitools import port_number
from services.viz.live import DEFAULT_PORT
from services.viz.serve import ServeConfig, main


def parse(argv: Sequence[str] | None = None) -> ServeConfig:
    p = argparse.ArgumentParser(
        prog="python -m services.viz",
        description="Serve the bus of one robot live to Foxglove (WebSocket, foxglove.sdk.v1): the robot and terrain "
        "in 3D, the depth image, joint states, service logs and every bus topic (docs/foxglove.md).",
    )
    p.add_argument("--port", type=port_number, default=DEFAULT_PORT, help=f"WebSocket port (default {DEFAULT_PORT})")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (0.0.0.0: reachable from elsewhere)")
    args = p.parse_args(argv)
    return ServeConfig(port=args.port, host=args.host, bus=BusConfig.from_env())


if __name__ == "__main__":
    sys.exit(main(parse()))
