"""The launcher's control server: ``LauncherRequest`` queries on ``cns/<robot>/launcher/<host>/control``.

Queries arrive in a ring channel that the launcher's main loop drains (``requests``), so Zenoh's threads
never wait on the launcher, and replies go out from the main loop (replying to a query from another thread
than the one it arrived on is supported by zenoh; ``tests/test_launcher.py`` checks it). What a request
does is the launcher's business (``Controlled``); this module decodes, dispatches and replies.
"""

from __future__ import annotations

import contextlib
import signal
from dataclasses import dataclass
from typing import Protocol

import zenoh
from google.protobuf.message import DecodeError

from schemas.launcher_pb2 import LauncherCommand, LauncherReply, LauncherRequest, ProcessState
from schemas.topics import key as topic_key
from services.bus.node import now_ns

RING_CAPACITY = 64
"""queries held until the main loop drains them"""


def state_name(state: int) -> str:
    """``ProcessState`` value -> lower-case name (``healthy``, ``backoff``, ...)."""
    return ProcessState.Name(state).removeprefix("PROCESS_STATE_").lower()


def parse_signal(name: str) -> signal.Signals:
    """``KILL``, ``sigkill``, ``SIGKILL`` or ``9`` -> the signal; ValueError if unknown."""
    text = name.strip().upper() or "SIGTERM"
    if text.isdigit():
        return signal.Signals(int(text))
    try:
        return signal.Signals[text if text.startswith("SIG") else f"SIG{text}"]
    except KeyError:
        raise ValueError(f"unknown signal {name!r} (e.g. TERM, KILL, INT, STOP, CONT)") from None


@dataclass(frozen=True)
class Row:
    """One service in a reply."""

    name: str
    state: int
    """``ProcessState`` value"""
    restarts: int
    pid: int
    """0: no process"""
    exit_code: int | None


class Controlled(Protocol):
    """What the control server asks of the launcher; a request method returns '' or why it was refused."""

    host: str
    sim_tick: int

    def rows(self) -> list[Row]: ...

    def request_down(self) -> None: ...

    def request_restart(self, name: str) -> str: ...

    def request_kill(self, name: str, signal_name: str) -> str: ...


class ControlServer:
    """The queryable of one launcher's host; ``serve`` every query of ``requests()`` from the main loop."""

    def __init__(self, session: zenoh.Session, robot: str, host: str) -> None:
        self.key = topic_key("launcher_control", robot, host=host)
        self._queries = session.declare_queryable(self.key, zenoh.handlers.RingChannel(RING_CAPACITY))

    def requests(self) -> list[zenoh.Query]:
        """The queries that arrived since the last call (never blocks)."""
        out = []
        while (q := self._queries.try_recv()) is not None:
            out.append(q)
        return out

    def serve(self, query: zenoh.Query, launcher: Controlled) -> None:
        """Carry out one LauncherRequest and reply."""
        req = _decode(query)
        if req is None:
            return self.reply(query, launcher, ok=False, error="cannot decode the LauncherRequest")
        cmd = req.command
        if cmd == LauncherCommand.LAUNCHER_COMMAND_PS:
            return self.reply(query, launcher)
        if cmd == LauncherCommand.LAUNCHER_COMMAND_DOWN:
            launcher.request_down()
            return self.reply(query, launcher)
        if cmd == LauncherCommand.LAUNCHER_COMMAND_RESTART:
            error = launcher.request_restart(req.service)
        elif cmd == LauncherCommand.LAUNCHER_COMMAND_KILL:
            error = launcher.request_kill(req.service, req.signal)
        else:
            error = f"unknown command {cmd}"
        return self.reply(query, launcher, ok=not error, error=error)

    def reply(self, query: zenoh.Query, launcher: Controlled, ok: bool = True, error: str = "") -> None:
        """A LauncherReply with every service's row."""
        reply = LauncherReply(host=launcher.host, ok=ok, error=error)
        reply.header.sim_tick = launcher.sim_tick
        reply.header.send_time_ns = now_ns()
        for r in launcher.rows():
            st = reply.services.add(name=r.name, state=r.state, restarts=r.restarts, pid=r.pid)
            if r.exit_code is not None:
                st.exit_code = r.exit_code
        with contextlib.suppress(zenoh.ZError):
            query.reply(self.key, reply.SerializeToString())
        query.drop()

    def close(self, launcher: Controlled) -> None:
        """Answer what arrived while stopping (ps and down carried out, the rest refused), then undeclare."""
        for q in self.requests():
            req = _decode(q)
            done = req is not None and req.command in (
                LauncherCommand.LAUNCHER_COMMAND_PS,
                LauncherCommand.LAUNCHER_COMMAND_DOWN,
            )
            error = "" if done else f"launcher of host {launcher.host} is shutting down"
            self.reply(q, launcher, ok=done, error=error)
        with contextlib.suppress(zenoh.ZError):
            self._queries.undeclare()


def _decode(query: zenoh.Query) -> LauncherRequest | None:
    req = LauncherRequest()
    try:
        req.ParseFromString(query.payload.to_bytes() if query.payload is not None else b"")
    except DecodeError:
        return None
    return req
