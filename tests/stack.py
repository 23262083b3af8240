"""Helpers for whole-stack tests: real service processes on a private loopback hub."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

from services.bus.config import BusConfig
from services.bus.node import Input, Node
from services.constants import CPG_DT_S

ROOT = Path(__file__).resolve().parents[1]
T = TypeVar("T")


def free_port() -> int:
    """A free TCP port on loopback (the hub and control endpoints of one test)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_for(
    cond: Callable[[], T],
    timeout_s: float,
    what: str,
    step_s: float = 0.02,
    every: Callable[[], None] | None = None,
) -> T:
    """Poll ``cond`` every ``step_s`` [s] until it returns something truthy, and return that; fail naming ``what``
    and the last value after ``timeout_s`` [s]. An AssertionError inside ``cond`` counts as not yet; ``every`` runs
    before each poll (e.g. publish again)."""
    end = time.monotonic() + timeout_s
    last: Any = None
    while time.monotonic() < end:
        if every is not None:
            every()
        try:
            last = cond()
        except AssertionError as e:
            last = e
        else:
            if last:
                return last
        time.sleep(step_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}; last: {last!r}")


def hold_for(cond: Callable[[], Any], duration_s: float, what: str, step_s: float = 0.02) -> None:
    """Poll ``cond`` for ``duration_s`` [s]; fail naming ``what`` as soon as it is falsy (a thing that must not
    happen can only be watched for a while)."""
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        assert cond(), f"{what} stopped holding within {duration_s} s"
        time.sleep(step_s)


def wait_sim_s(inp: Input[Any], sim_s: float, timeout_s: float, what: str) -> Any:
    """Poll ``inp`` (a stamped message) until its sim tick is ``sim_s`` [s] of sim time past the one it held at the
    call; that message. Waits on the sim's clock, not the wall's, so a slow machine does not shorten the interval."""
    inp.poll()
    start = inp.latest.header.sim_tick if inp.latest is not None else 0
    ticks = round(sim_s / CPG_DT_S)

    def past() -> Any:
        inp.poll()
        m = inp.latest
        return m if m is not None and m.header.sim_tick >= start + ticks else None

    return wait_for(past, timeout_s, f"{what} ({sim_s} s of sim time)")


class Stack:
    """Start ``python -m services.<name>`` processes on one private hub; a probe Node watches."""

    def __init__(self, hub: str | None = None) -> None:
        self.hub = hub or f"tcp/127.0.0.1:{free_port()}"
        self.env = {**os.environ, "CNS_ZENOH_HUB": self.hub, "PYTHONPATH": str(ROOT)}
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.probe = Node("probe", BusConfig(hub=self.hub))
        self.watch = self.probe.watch()

    def start(self, name: str, *args: str, env: dict[str, str] | None = None) -> subprocess.Popen[bytes]:
        cmd = [sys.executable, "-m", f"services.{name}", *args]
        p = subprocess.Popen(cmd, env={**self.env, **(env or {})}, cwd=ROOT, start_new_session=True)
        self.procs[name] = p
        return p

    def alive(self, name: str) -> bool:
        self.watch.poll()
        return self.watch.alive(name)

    def wait_alive(self, name: str, timeout_s: float = 20.0) -> None:
        wait_for(lambda: self.alive(name), timeout_s, f"{name} to be alive")

    def signal(self, name: str, sig: signal.Signals) -> None:
        os.kill(self.procs[name].pid, sig)

    def close(self) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                try:
                    os.kill(p.pid, signal.SIGCONT)
                    p.terminate()
                    p.wait(5)
                except (ProcessLookupError, subprocess.TimeoutExpired):
                    p.kill()
                    p.wait(5)
        self.probe.close()

    def __enter__(self) -> Stack:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@contextmanager
def cpu_burners(n: int) -> Iterator[list[subprocess.Popen[bytes]]]:
    """``n`` processes that each keep one core busy (a pure-Python spin) for the ``with`` block: a loaded machine,
    as CI's neighbours or a training beside the stack make it (issue 17: lockstep under load)."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield procs
    finally:
        for p in procs:
            p.kill()
            p.wait(5)


def steady_mid_checkpoint(tmp_path: Path) -> Path:
    """A real mid network whose output is constant: μ = -0.5, ω = -0.95 (a steady tripod, unlike a random
    network, which may tip the robot over before the test kills it)."""
    import torch

    from services.learning.checkpoint import save_policy
    from services.learning.networks import TanhGaussianActor
    from services.mid.policy_io import MID_ACT_DIM, MID_OBS_DIM, MID_OBS_LAYOUT, MID_SPEC

    actor = TanhGaussianActor(MID_OBS_DIM, MID_ACT_DIM, hidden=(32, 32))
    with torch.no_grad():
        actor.mean.weight.zero_()
        actor.mean.bias.copy_(torch.atanh(torch.tensor([-0.5] * 6 + [-0.95] * 6)))
    return save_policy(tmp_path / "steady.pt", actor, MID_SPEC, MID_OBS_LAYOUT, notes="constant output, not trained")
