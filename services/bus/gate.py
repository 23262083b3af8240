"""The start gate of ``cns up``: the body stands still until every level of its host is healthy.

The launcher opens the gate by the state of its own heartbeat (``cns/<robot>/launcher/heartbeat``):
``WAITING`` while a level is still starting, ``RUNNING`` from the moment every one is healthy (or has
given up). A sim started with the gate (``--start-gate``) holds tick 0 until the launcher of its host
says ``RUNNING``, so the episode clock starts when the whole stack can act. The gate is latched: once
open it stays open, whatever the launcher says later.
"""

from __future__ import annotations

import zenoh
from google.protobuf.message import DecodeError

from schemas.heartbeat_pb2 import Heartbeat, ServiceState
from schemas.topics import key as topic_key

LAUNCHER_NODE = "launcher"
"""bus name of every host's launcher (its heartbeat carries the host)"""
CLOSED_STATE = ServiceState.SERVICE_STATE_WAITING
"""the launcher's heartbeat state while the gate is closed"""
OPEN_STATE = ServiceState.SERVICE_STATE_RUNNING
"""the launcher's heartbeat state once the gate is open"""


class StartGate:
    """Watches the heartbeats of the launcher of ``host``; ``open()`` turns True once it says ``OPEN_STATE``."""

    def __init__(self, session: zenoh.Session, robot: str, host: str) -> None:
        self.host = host
        self.key = topic_key("heartbeat", robot, service=LAUNCHER_NODE)
        self._sub = session.declare_subscriber(self.key, zenoh.handlers.FifoChannel(256))
        self._open = False

    def open(self) -> bool:
        """True from the first heartbeat of this host's launcher in ``OPEN_STATE`` on (never blocks)."""
        while not self._open and (s := self._sub.try_recv()) is not None:
            hb = Heartbeat()
            try:
                hb.ParseFromString(s.payload.to_bytes())
            except DecodeError:
                continue
            self._open = hb.host == self.host and hb.state == OPEN_STATE
        return self._open

    def close(self) -> None:
        self._sub.undeclare()
