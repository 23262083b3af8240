"""``python -m services.sim``: the body on the bus (see services/sim/node.py)."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from services.constants import MID_PERIOD_TICKS
from services.sim.damage import leg_index
from services.sim.node import SimConfig, main
from services.sim.tasks import build_task, scene_from_env


def parse(argv: Sequence[str] | None = None) -> SimConfig:
    """The service's settings from its command line."""
    p = argparse.ArgumentParser(prog="python -m services.sim", description=__doc__)
    p.add_argument(
        "--clock", choices=["realtime", "lockstep"], default="realtime", help="clock mode (default realtime)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the initial-state noise")
    p.add_argument("--scene", default="flat", help="scene name")
    p.add_argument("--max-ticks", type=int, default=0, help="stop after N ticks (0: run until SIGINT/SIGTERM)")
    p.add_argument("--broken-leg", action="append", default=[], metavar="LEG", help="break a leg from the start")
    p.add_argument("--task", choices=["stairs", "gap", "alley", "slope"], help="task course instead of flat ground")
    p.add_argument("--level", type=int, choices=range(1, 6), default=1, metavar="1..5", help="task level")
    p.add_argument("--task-seed", type=int, default=0, help="seed of the task's targets")
    p.add_argument(
        "--block-ticks",
        type=int,
        choices=range(1, 121),
        default=MID_PERIOD_TICKS,
        metavar="1..120",
        help=f"lockstep: step up to N ticks on one block of targets from the cpg (default {MID_PERIOD_TICKS}, one mid "
        "period; 1: one round trip per tick)",
    )
    p.add_argument(
        "--start-gate", action="store_true", help="hold tick 0 until the launcher opens the start gate (cns up)"
    )
    a = p.parse_args(argv)
    a.broken_leg += [x for x in os.environ.get("CNS_BROKEN_LEGS", "").split(",") if x]  # cns up --broken-leg
    try:
        for leg in a.broken_leg:
            leg_index(leg)
        # without --task: the world the launcher asked for (CNS_TASK, CNS_TERRAIN, ...), else flat ground
        world = build_task(a.task, a.level, a.task_seed) if a.task else scene_from_env()
    except ValueError as e:
        p.error(str(e))
    return SimConfig(
        clock=a.clock,
        seed=a.seed,
        scene=a.scene,
        max_ticks=a.max_ticks,
        broken_legs=tuple(a.broken_leg),
        world=world,
        start_gate=a.start_gate,
        block_ticks=a.block_ticks,
    )


if __name__ == "__main__":
    sys.exit(main(parse()))
