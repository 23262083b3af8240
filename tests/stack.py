"""Helpers for whole-stack tests: real service processes on a private loopback hub."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from services.bus.config import BusConfig
from services.bus.node import Node

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_for(cond: Callable[[], Any], timeout_s: float, what: str, step_s: float = 0.02) -> Any:
    """Poll ``cond`` until it returns something truthy; fail with ``what`` after ``timeout_s``."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        v = cond()
        if v:
            return v
        time.sleep(step_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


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


def steady_mid_checkpoint(tmp_path: Path) -> Path:
    """A real mid network whose output is constant: μ = -0.5, ω = -0.95 (a steady tripod, unlike a random
    network, which may tip the robot over before the test kills it)."""
    import torch

    from services.learning.checkpoint import save_policy
    from services.learning.networks import TanhGaussianActor
    from services.mid.policy_io import MID_ACT_DIM, MID_OBS_DIM, MID_OBS_LAYOUT

    actor = TanhGaussianActor(MID_OBS_DIM, MID_ACT_DIM, hidden=(32, 32))
    with torch.no_grad():
        actor.mean.weight.zero_()
        actor.mean.bias.copy_(torch.atanh(torch.tensor([-0.5] * 6 + [-0.95] * 6)))
    return save_policy(tmp_path / "steady.pt", actor, "mid", MID_OBS_LAYOUT, notes="constant output, not trained")
