"""``python -m services.sim``: the body on the bus (see services/sim/node.py)."""

from __future__ import annotations

import argparse
import sys

from services.sim.damage import leg_index
from services.sim.node import SimConfig, main


def parse(argv: list[str] | None = None) -> SimConfig:
    p = argparse.ArgumentParser(prog="python -m services.sim", description=__doc__)
    p.add_argument(
        "--clock", choices=["realtime", "lockstep"], default="realtime", help="clock mode (default realtime)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the initial-state noise")
    p.add_argument("--scene", default="flat", help="scene name")
    p.add_argument("--max-ticks", type=int, default=0, help="stop after N ticks (0: run until SIGINT/SIGTERM)")
    p.add_argument("--broken-leg", action="append", default=[], metavar="LEG", help="break a leg from the start")
    a = p.parse_args(argv)
    for leg in a.broken_leg:
        try:
            leg_index(leg)
        except ValueError as e:
            p.error(str(e))
    return SimConfig(clock=a.clock, seed=a.seed, scene=a.scene, max_ticks=a.max_ticks, broken_legs=tuple(a.broken_leg))


if __name__ == "__main__":
    sys.exit(main(parse()))
