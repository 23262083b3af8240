"""``python -m services.sim``: the body on the bus (see services/sim/node.py)."""

from __future__ import annotations

import argparse
import os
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
    env = os.environ
    p.add_argument(
        "--task",
        choices=["stairs", "gap", "alley", "slope"],
        default=env.get("CNS_TASK") or None,
        help="task course instead of flat ground (default $CNS_TASK)",
    )
    p.add_argument(
        "--level",
        type=int,
        choices=range(1, 6),
        default=int(env.get("CNS_TASK_LEVEL", "1")),
        metavar="1..5",
        help="task level (default $CNS_TASK_LEVEL or 1)",
    )
    p.add_argument(
        "--task-seed",
        type=int,
        default=int(env.get("CNS_TASK_SEED", "0")),
        help="seed of the task's targets (default $CNS_TASK_SEED or 0)",
    )
    a = p.parse_args(argv)
    a.broken_leg += [x for x in env.get("CNS_BROKEN_LEGS", "").split(",") if x]
    for leg in a.broken_leg:
        try:
            leg_index(leg)
        except ValueError as e:
            p.error(str(e))
    return SimConfig(
        clock=a.clock,
        seed=a.seed,
        scene=a.scene,
        max_ticks=a.max_ticks,
        broken_legs=tuple(a.broken_leg),
        task=a.task,
        level=a.level,
        task_seed=a.task_seed,
    )


if __name__ == "__main__":
    sys.exit(main(parse()))
