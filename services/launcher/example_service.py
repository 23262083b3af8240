"""A minimal service, as the launcher sees one: ``python -m services.launcher.example_service``.

What the launcher relies on, and nothing else:
- bus settings from the environment (``BusConfig.from_env``: CNS_ROBOT, CNS_ZENOH_HUB, ...);
- a ``Node`` named like the service (liveliness token ``cns/<robot>/alive/<name>``) that beats
  at 10 Hz from the main loop, so a hung loop (SIGSTOP) stops beating;
- exit code 0 after SIGTERM or SIGINT, the session closed explicitly.

The options exist for the launcher's tests and docs: be the hub like the sim (``--hub``), crash
(``--exit-after``), start slowly (``--start-delay``), ignore SIGTERM (``--ignore-term``), publish a
fake ``body_state`` walking in a straight line (``--walk``), create a file (``--touch``).
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from schemas.body_state_pb2 import BodyState
from schemas.heartbeat_pb2 import ServiceState
from services.bus.config import BusConfig
from services.bus.node import Node

LOOP_PERIOD_S = 0.02


def parse(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m services.launcher.example_service", description=__doc__)
    p.add_argument("--name", default=os.environ.get("CNS_SERVICE", "example"), help="node name (default $CNS_SERVICE)")
    p.add_argument("--hub", action="store_true", help="listen on the hub endpoint, as the sim does")
    p.add_argument("--exit-after", type=float, metavar="S", help="exit by itself after S seconds")
    p.add_argument("--exit-code", type=int, default=1, help="exit code of --exit-after (default 1)")
    p.add_argument("--start-delay", type=float, default=0.0, metavar="S", help="wait S seconds before joining the bus")
    p.add_argument("--ignore-term", action="store_true", help="ignore SIGTERM (only SIGKILL stops it)")
    p.add_argument("--walk", type=float, metavar="M_S", help="publish body_state moving forward at M_S m/s")
    p.add_argument("--yaw-deg", type=float, default=0.0, help="heading of --walk [deg]")
    p.add_argument("--touch", metavar="PATH", help="create PATH at start (stands in for a recorder's output)")
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse(argv)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, signal.SIG_IGN if args.ignore_term else (lambda *_: stop.set()))
    if stop.wait(args.start_delay):
        return 0
    if args.touch:
        Path(args.touch).parent.mkdir(parents=True, exist_ok=True)
        Path(args.touch).touch()
    print(f"{args.name}: up, pid {os.getpid()}", flush=True)
    t0 = time.monotonic()
    with Node(args.name, BusConfig.from_env(is_hub=args.hub)) as node:
        body = node.output("body_state") if args.walk is not None else None
        node.set_state(ServiceState.SERVICE_STATE_RUNNING)
        tick = 0
        while not stop.is_set():
            t = time.monotonic() - t0
            if args.exit_after is not None and t >= args.exit_after:
                print(f"{args.name}: exiting with code {args.exit_code}", flush=True)
                return args.exit_code
            if body is not None:
                yaw, d = math.radians(args.yaw_deg), args.walk * t
                msg = BodyState(
                    position=[d * math.cos(yaw), d * math.sin(yaw), 0.05],
                    orientation=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)],
                    linear_velocity=[args.walk * math.cos(yaw), args.walk * math.sin(yaw), 0.0],
                    angular_velocity=[0.0, 0.0, 0.0],
                )
                body.put(msg, tick)
            node.heartbeat(tick)
            tick += 1
            stop.wait(LOOP_PERIOD_S)
        node.set_state(ServiceState.SERVICE_STATE_STOPPING)
    print(f"{args.name}: stopped", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
