"""Talk to running launchers over Zenoh: ``cns ps | kill | restart | down`` from any machine.

    from services.launcher.client import LauncherClient
    with LauncherClient() as client:             # every launcher of robot $CNS_ROBOT
        for s in client.ps():
            print(s.host, s.name, s.state, s.restarts)
        client.kill("cpg", "KILL")
        client.restart("cpg")
        client.down()

Each call is a short-lived ``Node("cli")`` that connects to the hub and to the local launcher's
control endpoint (so it works while the sim, the hub, is down), waits until a launcher is on the bus,
and sends one ``LauncherRequest`` as a query on ``cns/<robot>/launcher/<host>/control`` (host ``*``:
every launcher). Every launcher answers with a ``LauncherReply`` for its host. ``LauncherUnreachable``
(one line) when none answers. ``LauncherClient`` keeps one session for several requests.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass

import zenoh
from google.protobuf.message import DecodeError

from schemas.launcher_pb2 import LauncherCommand, LauncherReply, LauncherRequest
from schemas.topics import key as topic_key
from schemas.topics import liveliness_key
from services.bus.config import DEFAULT_HUB, DEFAULT_LISTEN, DEFAULT_ROBOT, BusConfig
from services.bus.node import Node, now_ns
from services.launcher.config import DEFAULT_CONTROL
from services.launcher.control import parse_signal, state_name

DEFAULT_TIMEOUT_S = 5.0
"""how long to wait for launchers to be seen and to answer [s]"""
DOWN_TIMEOUT_S = 120.0
"""``down`` is answered once everything is stopped (each service has ``stop_timeout_s``) [s]"""
SETTLE_S = 0.2
"""after the first launcher is seen, time for the others' declarations to arrive [s]"""
BLIND_S = 0.5
"""ask even without having seen a launcher's token after this long [s]"""
HANDSHAKE_TIMEOUT_MS = 1000
"""the cli's Zenoh link handshake timeout (default 10 s) [ms]"""


class LauncherUnreachable(RuntimeError):
    """No launcher answered; the message says where the client looked."""


class LauncherRefused(RuntimeError):
    """Launchers answered but none carried out the request (unknown service, signal, ...)."""


@dataclass(frozen=True)
class ServiceStatus:
    """One row of ``cns ps``."""

    host: str
    """host of the launcher that runs it"""
    name: str
    """service name"""
    state: str
    """pending, starting, healthy, unresponsive, backoff, exited or failed"""
    restarts: int
    """restarts since cns up [-]"""
    pid: int
    """process id on its host; 0 when not running"""
    exit_code: int | None
    """last exit code (negative: killed by that signal); None: has not exited"""


@dataclass(frozen=True)
class _CliBus(BusConfig):
    """The cli's session: a short handshake timeout. Gossip makes the cli connect to every peer; one
    frozen by SIGSTOP accepts the TCP connection but never answers the handshake, and ``close()``
    waits for that handshake (10 s by default)."""

    def zenoh_config(self) -> zenoh.Config:
        c = super().zenoh_config()
        c.insert_json5("transport/unicast/open_timeout", str(HANDSHAKE_TIMEOUT_MS))
        return c


def statuses(replies: Sequence[LauncherReply]) -> list[ServiceStatus]:
    """The service rows of launcher replies, by host then launch-file order."""
    rows = []
    for r in sorted(replies, key=lambda r: r.host):
        for s in r.services:
            code = s.exit_code if s.HasField("exit_code") else None
            rows.append(ServiceStatus(r.host, s.name, state_name(s.state), s.restarts, s.pid, code))
    return rows


def _env_list(name: str) -> tuple[str, ...]:
    return tuple(e.strip() for e in os.environ.get(name, "").split(",") if e.strip())


class LauncherClient:
    """One bus session for launcher requests; close it (or use ``with``)."""

    def __init__(
        self,
        robot: str | None = None,
        hub: str | None = None,
        connect: Sequence[str] | None = None,
        host: str = "*",
    ) -> None:
        """``connect``: endpoints besides the hub; default ``$CNS_LAUNCHER_CONTROL`` (or 7446) and
        ``$CNS_ZENOH_CONNECT``. ``host``: which launcher to ask (``*``: all)."""
        self.robot = robot or os.environ.get("CNS_ROBOT", DEFAULT_ROBOT)
        self.hub = hub or os.environ.get("CNS_ZENOH_HUB", DEFAULT_HUB)
        if connect is None:
            connect = (os.environ.get("CNS_LAUNCHER_CONTROL", DEFAULT_CONTROL), *_env_list("CNS_ZENOH_CONNECT"))
        self.connect = tuple(connect)
        self.host = host
        self.key = topic_key("launcher_control", self.robot, host=host)
        env = BusConfig.from_env()  # the secure profile of $CNS_SECURE_DIR, with this host's cli certificate
        bus = _CliBus(
            robot=self.robot,
            hub=self.hub,
            listen=(DEFAULT_LISTEN,),
            connect=self.connect,
            secure_dir=env.secure_dir,
            secure_host=env.secure_host,
        )
        self._opened_s = time.monotonic()
        try:
            self._node = Node("cli", bus)
        except zenoh.ZError as e:
            raise LauncherUnreachable(f"cannot open the bus (hub {self.hub}): {e}") from None
        self._launchers = self._node.session.liveliness().declare_subscriber(
            liveliness_key("launcher", self.robot), zenoh.handlers.RingChannel(16), history=True
        )
        self._seen = False

    def _where(self) -> str:
        return f"{self.key} (hub {self.hub}, connect {', '.join(self.connect) or '-'})"

    def _poll_launchers(self) -> None:
        """Note a launcher's liveliness token (the first time: give the others' declarations a moment)."""
        while (s := self._launchers.try_recv()) is not None:
            if s.kind == zenoh.SampleKind.PUT and not self._seen:
                self._seen = True
                time.sleep(SETTLE_S)

    def request(
        self,
        command: LauncherCommand,
        service: str = "",
        signal: str = "",
        timeout_s: float = DEFAULT_TIMEOUT_S,
    ) -> list[LauncherReply]:
        """Send one request; the replies of every launcher that answered (at least one).

        Asks as soon as a launcher's token is seen (or after ``BLIND_S`` without one) and asks again
        while nobody answers: a query that finds no queryable returns at once, so this only waits
        for declarations still on their way.
        """
        req = LauncherRequest(command=command, service=service, signal=signal)
        req.header.sim_tick = 0
        req.header.send_time_ns = now_ns()
        payload = req.SerializeToString()
        deadline = time.monotonic() + timeout_s
        while True:
            self._poll_launchers()
            if self._seen or time.monotonic() - self._opened_s > BLIND_S:
                replies = self._get(payload, deadline)
                if replies:
                    return replies
            if time.monotonic() >= deadline:
                if not self._seen:
                    raise LauncherUnreachable(
                        f"no launcher on the bus after {timeout_s:g} s at {self._where()}; is `cns up` running?"
                    )
                raise LauncherUnreachable(f"no launcher answered within {timeout_s:g} s on {self._where()}")
            time.sleep(0.05)

    def _get(self, payload: bytes, deadline: float) -> list[LauncherReply]:
        replies = []
        for r in self._node.session.get(
            self.key,
            payload=payload,
            target=zenoh.QueryTarget.ALL,
            consolidation=zenoh.ConsolidationMode.NONE,
            timeout=max(deadline - time.monotonic(), 0.1),
        ):
            if r.ok is None:
                continue
            reply = LauncherReply()
            try:
                reply.ParseFromString(r.ok.payload.to_bytes())
            except DecodeError:
                continue
            replies.append(reply)
        return replies

    def _carried_out(self, replies: list[LauncherReply], what: str) -> list[LauncherReply]:
        if any(r.ok for r in replies):
            return replies
        errors = "; ".join(f"{r.host}: {r.error}" for r in replies)
        raise LauncherRefused(f"{what}: {errors}")

    def ps(self, timeout_s: float = DEFAULT_TIMEOUT_S) -> list[ServiceStatus]:
        """Services of every launcher that answered."""
        return statuses(self.request(LauncherCommand.LAUNCHER_COMMAND_PS, timeout_s=timeout_s))

    def kill(self, name: str, signal: str = "TERM", timeout_s: float = DEFAULT_TIMEOUT_S) -> list[ServiceStatus]:
        """Send a signal to a service (its restart policy then applies); the new statuses."""
        sig = parse_signal(signal).name  # ValueError before anything is sent
        replies = self.request(LauncherCommand.LAUNCHER_COMMAND_KILL, name, sig, timeout_s)
        return statuses(self._carried_out(replies, f"kill {name}"))

    def restart(self, name: str, timeout_s: float = 60.0) -> list[ServiceStatus]:
        """Stop a service (TERM, KILL after its grace) and start it again."""
        replies = self.request(LauncherCommand.LAUNCHER_COMMAND_RESTART, name, timeout_s=timeout_s)
        return statuses(self._carried_out(replies, f"restart {name}"))

    def down(self, timeout_s: float = DOWN_TIMEOUT_S) -> list[ServiceStatus]:
        """Stop every service of every launcher asked (answered once stopped); the launchers exit."""
        replies = self.request(LauncherCommand.LAUNCHER_COMMAND_DOWN, timeout_s=timeout_s)
        return statuses(self._carried_out(replies, "down"))

    def close(self) -> None:
        self._launchers.undeclare()
        self._node.close()

    def __enter__(self) -> LauncherClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
