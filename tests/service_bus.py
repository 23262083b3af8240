"""A test's own hub on a free loopback port, standing in for a service's neighbours, and the service under test as
a subprocess on it.

Each bus gets a robot name of its own, so it meets no other stack on this machine. Waits are on conditions, with
timeouts.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import zenoh

from schemas.clock_pb2 import Clock, ClockMode
from schemas.heartbeat_pb2 import Heartbeat, ServiceState
from schemas.topics import key as topic_key
from services.bus.config import BusConfig
from services.bus.node import Input, Node
from services.constants import CPG_DT_S
from tests.messages import home_proprioception
from tests.stack import ROOT, free_port, wait_for

WAIT_S = 10.0  # longest wait for one condition [s]
POLL_S = 0.002  # polling period of the waits [s]


class Bus:
    """The test's hub node (it plays the sim and the cpg) and a heartbeat log of the service under test."""

    def __init__(self, service: str) -> None:
        port = free_port()
        self.robot = f"t{os.getpid()}x{port}"
        self.hub_endpoint = f"tcp/127.0.0.1:{port}"
        self.node = Node("sim", BusConfig(robot=self.robot, hub=self.hub_endpoint, is_hub=True))
        self.service = service
        self._beats = self.node.session.declare_subscriber(
            topic_key("heartbeat", self.robot, service=service), zenoh.handlers.FifoChannel(1024)
        )
        self.beat: Heartbeat | None = None
        self.out = {t: self.node.output(t) for t in ("proprioception", "cpg_state", "skill", "clock")}
        self.out["privileged_terrain"] = self.node.output("privileged_terrain")

    def env(self) -> dict[str, str]:
        return {**os.environ, "CNS_ZENOH_HUB": self.hub_endpoint, "CNS_ROBOT": self.robot, "PYTHONPATH": str(ROOT)}

    def poll_beats(self) -> Heartbeat | None:
        while (s := self._beats.try_recv()) is not None:
            hb = Heartbeat()
            hb.ParseFromString(s.payload.to_bytes())
            self.beat = hb
        return self.beat

    def counter(self, kind: str, topic: str) -> int:
        hb = self.poll_beats()
        return 0 if hb is None else int(getattr(hb, kind).get(topic, 0))

    def wait_counted(self, kind: str, topic: str, publish: Callable[[], None], what: str) -> None:
        """Publish until the service's heartbeat counts one more ``kind`` on ``topic`` (again after 1 s)."""
        before = self.counter(kind, topic)
        last = [-1.0]

        def again() -> None:
            if time.monotonic() - last[0] > 1.0:
                publish()
                last[0] = time.monotonic()

        wait_for(lambda: self.counter(kind, topic) > before, WAIT_S, what, POLL_S, every=again)

    def wait_state(self, state: int, sim_tick: int) -> None:
        """Wait for a heartbeat with ``state``, meanwhile publishing Proprioception of ``sim_tick`` every
        50 ms (a tick of a period already decided), so that the service does not see the sim as absent."""
        last = [-1.0]

        def tick() -> None:
            if time.monotonic() - last[0] > 0.05:
                self.out["proprioception"].put(home_proprioception(sim_tick), sim_tick)
                last[0] = time.monotonic()

        name = ServiceState.Name(state)
        wait_for(lambda: self.poll_beats() is not None and self.beat.state == state, WAIT_S, name, POLL_S, every=tick)

    def put_raw(self, topic: str, payload: bytes) -> None:
        self.node.session.put(topic_key(topic, self.robot), payload)

    def close(self) -> None:
        self._beats.undeclare()
        self.node.close()


@contextmanager
def service(bus: Bus, *args: str) -> Iterator[subprocess.Popen[str]]:
    """A service subprocess on the test bus, killed (and waited for) on the way out. Once it is up, the test's sim
    tells it the clock mode (a realtime Clock, until the service counts it): the levels decide only once they
    know it, as a real sim publishes its Clock every tick."""
    proc = subprocess.Popen(
        [sys.executable, "-m", *args],
        env=bus.env(),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_for(
            lambda: proc.poll() is not None or (bus.poll_beats() is not None and bus.beat.pid == proc.pid),
            30.0,
            f"a heartbeat of {args}",
            POLL_S,
        )
        assert proc.poll() is None, proc.communicate()[1]
        if bus.beat is not None and "clock" in bus.beat.received:  # it listens to the clock
            realtime = Clock(sim_time_s=0.0, mode=ClockMode.CLOCK_MODE_REALTIME, dt_s=CPG_DT_S)
            bus.wait_counted("received", "clock", lambda: bus.out["clock"].put(realtime, 0), "the realtime Clock")
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate(timeout=10)


@contextmanager
def beating(node: Node) -> Iterator[Node]:
    """A test node that stands in for a service: RUNNING heartbeats at 20 Hz from a thread; closed after."""
    done = threading.Event()
    node.set_state(ServiceState.SERVICE_STATE_RUNNING)

    def beat() -> None:
        while not done.wait(0.05):
            node.heartbeat(force=True)

    thread = threading.Thread(target=beat, daemon=True)
    thread.start()
    try:
        yield node
    finally:
        done.set()
        thread.join()
        node.close()


def stop(proc: subprocess.Popen[str]) -> tuple[int, str]:
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=10)
    return proc.returncode, err


def _is_copy(a: Any, b: Any) -> bool:
    """``a`` repeats ``b``: the same tick and content, only seq and send time differ (``Output.repeat``)."""
    if a.header.sim_tick != b.header.sim_tick:
        return False
    a2, b2 = type(a)(), type(b)()
    a2.CopyFrom(a)
    b2.CopyFrom(b)
    a2.ClearField("header")
    b2.ClearField("header")
    return bool(a2.SerializeToString(deterministic=True) == b2.SerializeToString(deterministic=True))


def next_message(inp: Input, tick: int, what: str) -> Any:
    """The next message on ``inp`` that is not a copy of the last one read (lockstep re-sends an answer every 0.1 s
    while the sim stands at its tick, docs/bus.md); it must carry ``tick``."""
    last = inp.latest

    def fresh() -> Any:
        msg = inp.poll()
        return None if msg is None or (last is not None and _is_copy(msg, last)) else msg

    msg = wait_for(fresh, WAIT_S, what, POLL_S)
    assert msg.header.sim_tick == tick, f"{what}: got tick {msg.header.sim_tick}, expected {tick}"
    return msg
