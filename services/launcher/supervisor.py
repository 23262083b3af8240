"""The launcher's supervision: starts one host's services of a launch file and keeps them running (design brief §5).

    summary = Supervisor(load_default(), UpOptions(duration_s=20)).run()

- Start in dependency order: ``started`` waits for the process to be spawned, ``healthy`` for its
  liveliness token and a heartbeat from its process (``healthy_timeout_s``, then the dependent fails
  with a line saying what was missing). A dependency on another host's service waits for its token.
- Each process gets its own session (``start_new_session``): signals go to its process group only,
  and Ctrl-C in the terminal reaches the launcher alone, which then stops everything in order.
- Output: every line of a service, prefixed with its name (``console``), to the launcher's stdout
  (stderr with ``--json``) and to ``<run_dir>/<service>.log``.
- Restart policy (no | on-failure | always) with doubling backoff and ``max_restarts``. SIGSTOP and
  SIGCONT are delivered and shown (unresponsive), never counted as a failure.
- The launcher is ``Node("launcher")`` on the bus. Its Zenoh session is opened after the launch file
  and the run directory are ready; children are started with ``subprocess.Popen`` (fork + exec, so no
  child inherits the session). It answers ``cns ps | kill | restart | down`` through ``control``.
- It listens on the host's ``control`` endpoint; every child connects to it as well as to the hub, so
  the launcher sees its services, and ``cns ps`` reaches it, also while the hub (the sim) is down.
- Start gate (``services.bus.gate``): the launcher's heartbeat says ``WAITING`` until every service of
  its host is healthy (or failed, or past its ``healthy_timeout_s``), then ``RUNNING``; a sim started
  with ``--start-gate`` holds tick 0 until then. ``startup_s`` (launch to gate) and each service's
  ``healthy_s`` (launch to its first healthy) go into the summary.
- The sim's ``body_state`` feeds one ``runtime.episode.Episode`` (``summary.BodyTrack``): the summary's
  distance, falls and, on a task course, success, measured as ``cns walk`` and ``cns eval`` measure them.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import TextIO

import numpy as np
import zenoh
from google.protobuf.message import DecodeError

from schemas.body_state_pb2 import BodyState
from schemas.launcher_pb2 import ProcessState
from schemas.topics import key as topic_key
from schemas.topics import liveliness_key
from services.bus.config import DEFAULT_LISTEN, BusConfig
from services.bus.gate import CLOSED_STATE, OPEN_STATE
from services.bus.node import Node, PeerWatch
from services.bus.validate import check
from services.launcher.config import (
    LOCAL_HOST,
    PACKAGE_ROOT,
    LaunchFile,
    Planned,
    ServiceSpec,
    plan,
    run_values,
)
from services.launcher.console import Console, copy_output
from services.launcher.control import ControlServer, Row, parse_signal, state_name
from services.launcher.summary import BodyTrack, ServiceSummary, Summary
from services.sim import tasks

TICK_S = 0.02
"""period of the main loop [s]"""
UNRESPONSIVE_AFTER_S = 0.5
"""a running service whose last heartbeat is older than this is shown unresponsive [s] (5 missed beats)"""
GATE_SETTLE_S = 0.5
"""the start gate opens this long after the last service turned healthy [s]: the sim repeats tick 0 every 0.1 s
meanwhile, so a level that just came up answers tick 0 before the first step (else the high level, often the
last one up, missed tick 0 and the robot walked its first 0.6 s without a decision: docs/launcher.md)"""
MAX_BACKOFF_S = 30.0
"""cap of the doubling restart delay [s]"""
KILL_WAIT_S = 5.0
"""how long to wait for a SIGKILLed process to be reaped [s]"""

PENDING = ProcessState.PROCESS_STATE_PENDING
STARTING = ProcessState.PROCESS_STATE_STARTING
HEALTHY = ProcessState.PROCESS_STATE_HEALTHY
UNRESPONSIVE = ProcessState.PROCESS_STATE_UNRESPONSIVE
BACKOFF = ProcessState.PROCESS_STATE_BACKOFF
EXITED = ProcessState.PROCESS_STATE_EXITED
FAILED = ProcessState.PROCESS_STATE_FAILED
RUNNING_STATES = (STARTING, HEALTHY, UNRESPONSIVE)
SKIPPED = "skipped"


class LauncherError(RuntimeError):
    """The launcher cannot run (bus cannot be opened, run directory not writable); one line."""


def _describe_exit(code: int) -> str:
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exited with code {code}"


@dataclass(frozen=True)
class UpOptions:
    """Settings of one ``cns up``."""

    host: str = LOCAL_HOST
    """this launcher's host: it starts only services with this ``host``"""
    duration_s: float | None = None
    """stop everything after this many seconds; None: until a signal or ``cns down``"""
    record: bool | None = None
    """recording on/off; None: the launch file's ``record``"""
    json: bool = False
    """service output and launcher messages go to stderr (stdout is kept for one JSON summary)"""
    colour: bool | None = None
    """colour prefixes; None: when the output is a terminal and NO_COLOR is unset"""
    run: str | None = None
    """run id (directory name under ``runs``); None: the local time, YYYYmmdd-HHMMSS"""


@dataclass
class Service:
    """The launcher's view of one service of its host."""

    planned: Planned
    state: int = PENDING
    proc: subprocess.Popen[bytes] | None = None
    restarts: int = 0
    """respawns, automatic and by ``restart NAME``"""
    auto_restarts: int = 0
    """respawns by the restart policy (limited by max_restarts)"""
    exit_code: int | None = None
    started_once: bool = False
    spawned_s: float = -math.inf
    pending_s: float = field(default_factory=time.monotonic)
    restart_at_s: float = math.inf
    last_beat_s: float = -math.inf
    healthy_once: bool = False
    """healthy since the latest spawn"""
    first_healthy_s: float | None = None
    """monotonic time it was healthy for the first time in this run [s]"""
    reason: str = ""
    reader: threading.Thread | None = None

    @property
    def spec(self) -> ServiceSpec:
        return self.planned.spec

    @property
    def name(self) -> str:
        return self.planned.spec.name

    @property
    def pid(self) -> int:
        return self.proc.pid if self.proc is not None else 0

    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None


class Supervisor:
    """One host's launcher; ``run()`` blocks until a signal, ``down``, or the duration, then returns a Summary."""

    def __init__(self, launch: LaunchFile, options: UpOptions | None = None, stream: TextIO | None = None) -> None:
        self.launch = launch
        self.opt = options or UpOptions()
        self.host = self.opt.host
        self.run_id = self.opt.run or time.strftime("%Y%m%d-%H%M%S")
        self.run_dir = self._make_run_dir()
        self.values = run_values(launch, self.host, self.run_id)
        planned = plan(launch, self.host, self.run_id, self.opt.record)
        self.skipped = {p.name: p.skip for p in planned if p.skip is not None}
        self.services = {p.name: Service(p) for p in planned if p.skip is None}
        order = [s.name for s in launch.start_order()]
        self.order = [n for n in order if n in self.services]
        self._out = stream or (sys.stderr if self.opt.json else sys.stdout)
        self.console = Console(self._out, [p.name for p in planned], self.opt.colour)
        self._log = (self.run_dir / "launcher.log").open("a", encoding="utf-8")
        self._recorders = [s for s in self.services.values() if s.spec.enabled_if.record]
        self.body = BodyTrack(targets_m=_task_targets())
        self.sim_tick = 0
        self.launch_s = _process_start_s()
        """monotonic time this launcher's process started [s]: the zero of ``startup_s`` and ``healthy_s``"""
        self.gate_open_s: float | None = None
        """monotonic time the start gate opened [s]; None while closed"""
        self._tokens: dict[str, bool] = {}
        self._beats: dict[str, float] = {}
        self._signals = 0
        self._down_requested = False
        self._node: Node | None = None

    # -- setup -------------------------------------------------------------------------------------------
    def _make_run_dir(self) -> Path:
        base = (self.launch.root / self.launch.runs).resolve()
        name = self.run_id if self.host == LOCAL_HOST else f"{self.run_id}-{self.host}"
        for i in range(1000):
            d = base / (name if i == 0 else f"{name}-{i}")
            try:
                d.mkdir(parents=True, exist_ok=False)
            except FileExistsError:
                continue
            except OSError as e:
                raise LauncherError(f"cannot create the run directory {d}: {e.strerror or e}") from None
            self.run_id = d.name
            return d
        raise LauncherError(f"cannot create a run directory under {base}")

    def say(self, text: str) -> None:
        """A launcher message: console and launcher.log."""
        self.console.line("launcher", text)
        with contextlib.suppress(OSError, ValueError):
            self._log.write(f"{time.strftime('%H:%M:%S')} {text}\n")
            self._log.flush()

    def bus_config(self) -> BusConfig:
        """The launcher's own place on the bus: listens on its control endpoint, connects to the hub.

        Its session opens without waiting for the hub (the sim it is about to start); the sim connects
        to the control endpoint, so the link forms as soon as the sim is up."""
        h = self.launch.host_spec(self.host)
        env_connect = tuple(e.strip() for e in os.environ.get("CNS_ZENOH_CONNECT", "").split(",") if e.strip())
        return BusConfig(
            robot=self.launch.robot,
            hub=self.launch.hub,
            listen=(self.launch.control_of(self.host), *h.listen),
            connect=(*h.connect, *env_connect),
            open_wait_ms=0,
            secure_dir=None if self.launch.secure_dir is None else str(self.launch.secure_dir),
            secure_host=self.host,
        )

    def child_env(self, s: Service) -> dict[str, str]:
        """Environment of a child: the launcher's, CNS_* bus settings, then the file's and the service's env."""
        h = self.launch.host_spec(self.host)
        bus = self.bus_config()
        connect = dict.fromkeys((self.launch.control_of(self.host), *bus.connect))
        # children import the same services package as the launcher, wherever their working directory is
        paths = [str(PACKAGE_ROOT), *(p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p)]
        env = {
            **os.environ,
            "CNS_ROBOT": self.launch.robot,
            "CNS_ZENOH_HUB": self.launch.hub,
            "CNS_ZENOH_LISTEN": ",".join(h.listen) or DEFAULT_LISTEN,
            "CNS_ZENOH_CONNECT": ",".join(connect),
            "CNS_HOST": self.host,
            "CNS_SERVICE": s.name,
            "CNS_RUN_DIR": str(self.run_dir),
            "PYTHONUNBUFFERED": "1",
            "PYTHONPATH": os.pathsep.join(dict.fromkeys(paths)),
        }
        env.pop("CNS_SECURE_DIR", None)  # the launch file's profile, not the caller's shell, decides
        if self.launch.secure_dir is not None:
            env["CNS_SECURE_DIR"] = str(self.launch.secure_dir)
        env.update(s.planned.env)
        return env

    # -- bus ----------------------------------------------------------------------------------------------
    def _open_bus(self) -> None:
        try:
            node = Node("launcher", self.bus_config())
        except zenoh.ZError as e:
            control = self.launch.control_of(self.host)
            why = re.sub(r"\s+at /\S+?\.rs:\d+\.?", "", str(e))  # zenoh's source locations
            raise LauncherError(
                f"cannot open the bus (listen {control}, hub {self.launch.hub}): {why}; "
                f"is another launcher running for host {self.host}?"
            ) from None
        node.host = self.host
        node.set_state(CLOSED_STATE)
        self._node = node
        session = node.session
        self._control = ControlServer(session, self.launch.robot, self.host)
        self._watch = PeerWatch(session, self.launch.robot)
        self._body = session.declare_subscriber(
            topic_key("body_state", self.launch.robot), zenoh.handlers.RingChannel(256)
        )

    def _close_bus(self) -> None:
        if self._node is None:
            return
        self._control.close(self)  # arrived while stopping: ps and down are answered, the rest refused
        self._watch.close()
        with contextlib.suppress(zenoh.ZError):
            self._body.undeclare()
        self._node.close()
        self._node = None

    def _pump(self) -> None:
        """Read liveliness, heartbeats and body state (never blocks)."""
        self._watch.poll()
        for name, p in self._watch.peers.items():
            self._tokens[name], self._beats[name] = p.alive_token, p.last_beat_s
        for svc in self.services.values():
            peer = self._watch.peers.get(svc.spec.bus_name)
            if peer is not None and svc.proc is not None and _in_group(peer.pid, svc.proc.pid):
                svc.last_beat_s = peer.last_beat_s
        while (s := self._body.try_recv()) is not None:
            msg = BodyState()
            try:
                msg.ParseFromString(s.payload.to_bytes())
            except DecodeError:
                continue
            for tick_msg in [*msg.earlier, msg]:  # a lockstep block's earlier ticks first: every tick scored
                if check(tick_msg) is None:
                    self.body.update(tick_msg)
                    self.sim_tick = tick_msg.header.sim_tick

    # -- control (services.launcher.control asks, on the main loop) ---------------------------------------
    def rows(self) -> list[Row]:
        """Every service of this host, in launch-file order."""
        return [
            Row(name, s.state, s.restarts, s.pid, s.exit_code)
            for name in self.launch.names
            if (s := self.services.get(name)) is not None
        ]

    def request_down(self) -> None:
        self.say("down requested over the bus")
        self.down()
        self._down_requested = True

    def _named(self, name: str) -> Service | str:
        """The service, or why a request for it is refused."""
        s = self.services.get(name)
        if s is not None:
            return s
        where = f"skipped here ({self.skipped[name]})" if name in self.skipped else "not on this host"
        return f"{name or '(none)'}: {where} (host {self.host})"

    def request_restart(self, name: str) -> str:
        s = self._named(name)
        if isinstance(s, str):
            return s
        self.restart(s)
        return ""

    def request_kill(self, name: str, signal_name: str) -> str:
        s = self._named(name)
        if isinstance(s, str):
            return s
        try:
            sig = parse_signal(signal_name)
        except ValueError as e:
            return str(e)
        if not s.running():
            return f"{s.name} is not running ({state_name(s.state)})"
        self.say(f"{sig.name} -> {s.name} (pid {s.pid}), requested over the bus")
        _killpg(s.pid, sig)
        return ""

    # -- processes ---------------------------------------------------------------------------------------
    def _renice(self, s: Service, pid: int) -> None:
        """Its launch-file ``nice``, set before the child's interpreter starts any thread (they inherit it)."""
        try:
            os.setpriority(os.PRIO_PROCESS, pid, s.spec.nice)
        except PermissionError:
            self.say(f"{s.name}: cannot set nice {s.spec.nice} (a negative value needs root): it runs at 0")
        except ProcessLookupError:
            pass  # it is gone already: its exit is reported as usual

    def _spawn(self, s: Service) -> None:
        s.reason = ""
        log = (self.run_dir / f"{s.name}.log").open("a", encoding="utf-8")
        log.write(f"--- {time.strftime('%Y-%m-%d %H:%M:%S')} {' '.join(s.planned.argv)}\n")
        log.flush()
        try:
            proc = subprocess.Popen(
                s.planned.argv,
                cwd=self.launch.root,
                env=self.child_env(s),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        except OSError as e:
            log.close()
            s.state, s.proc, s.reason = FAILED, None, f"cannot start: {e.strerror or e}"
            self.say(f"{s.name} {s.reason} ({s.planned.argv[0]})")
            return
        if s.spec.nice:
            self._renice(s, proc.pid)
        if s.started_once:
            s.restarts += 1
        s.started_once = True
        s.proc, s.state, s.spawned_s = proc, STARTING, time.monotonic()
        s.last_beat_s, s.healthy_once, s.restart_at_s = -math.inf, False, math.inf
        assert proc.stdout is not None
        s.reader = threading.Thread(
            target=copy_output, args=(s.name, proc.stdout, log, self.console), name=f"out-{s.name}", daemon=True
        )
        s.reader.start()
        self.say(f"started {s.name} (pid {proc.pid}): {' '.join(s.planned.argv)}")

    def _reaped(self, s: Service, code: int) -> None:
        """Bookkeeping after a child exited; sweeps what is left of its process group."""
        _killpg(s.pid, signal.SIGKILL, quiet=True)
        if s.reader is not None:
            s.reader.join(timeout=1.0)
        s.exit_code, s.proc, s.reader = code, None, None

    def _on_exit(self, s: Service, code: int) -> None:
        """Apply the restart policy to a child that exited by itself (or by ``kill``)."""
        self._reaped(s, code)
        policy = s.spec.restart
        failure = code != 0
        what = _describe_exit(code)
        if policy == "always" or (policy == "on-failure" and failure):
            limit = s.spec.max_restarts
            if limit is not None and s.auto_restarts >= limit:
                s.state, s.reason = FAILED, f"{what}; gave up after {limit} restarts"
                self.say(f"{s.name} {s.reason}")
                return
            delay = min(s.spec.backoff_s * 2**s.auto_restarts, MAX_BACKOFF_S)
            s.state, s.restart_at_s = BACKOFF, time.monotonic() + delay
            self.say(f"{s.name} {what}; restart {s.auto_restarts + 1} in {delay:g} s (restart: {policy})")
            return
        s.state = EXITED
        self.say(f"{s.name} {what}; restart: {policy}, so it stays down until `cns restart {s.name}`")

    def _stop(self, s: Service, force: bool = False) -> None:
        """SIGTERM (and SIGCONT, for a stopped one), then SIGKILL after ``stop_timeout_s``; waits."""
        if s.proc is not None and (code := s.proc.poll()) is not None:  # exited since the last loop
            self._reaped(s, code)
            s.state = EXITED
            self.say(f"{s.name} {_describe_exit(code)}")
            return
        if s.proc is None:
            if s.state in (PENDING, BACKOFF):
                s.state = EXITED
            return
        grace = 0.0 if force else s.spec.stop_timeout_s
        self.say(f"stopping {s.name} (pid {s.pid})")
        _killpg(s.pid, signal.SIGTERM)
        _killpg(s.pid, signal.SIGCONT)
        if not self._wait_exit(s, grace, interruptible=True):
            self.say(f"{s.name} still running {grace:g} s after SIGTERM: SIGKILL")
            _killpg(s.pid, signal.SIGKILL)
            self._wait_exit(s, KILL_WAIT_S)
        code = s.proc.poll()
        if code is None:  # unkillable (uninterruptible sleep); leave it, say so
            self.say(f"{s.name} (pid {s.pid}) did not exit after SIGKILL")
            return
        self._reaped(s, code)
        s.state = EXITED
        self.say(f"{s.name} {_describe_exit(code)}")

    def _wait_exit(self, s: Service, timeout_s: float, interruptible: bool = False) -> bool:
        """Wait for a child to exit, reading the bus meanwhile; a second Ctrl-C cuts an interruptible wait."""
        deadline = time.monotonic() + timeout_s
        while s.proc is not None and s.proc.poll() is None:
            if time.monotonic() >= deadline or (interruptible and self._signals >= 2):
                return False
            if self._node is not None:
                self._pump()
            time.sleep(0.01)
        return True

    def restart(self, s: Service) -> None:
        """Stop (TERM, then KILL after the grace) and start again now, whatever its dependencies."""
        self.say(f"restart {s.name} requested")
        self._stop(s)
        s.auto_restarts = 0
        self._spawn(s)

    def down(self) -> None:
        """Stop every service, dependents first (reverse start order)."""
        for name in reversed(self.order):
            self._stop(self.services[name], force=self._signals >= 2)

    # -- main loop -------------------------------------------------------------------------------------------
    def _deps(self, s: Service, now: float) -> str | None:
        """'' when every dependency holds, None while waiting, else why the service cannot start."""
        for dep, cond in s.spec.depends_on.items():
            d = self.services.get(dep)
            if d is None:  # another host's service: its token (and heartbeat, for healthy) on the bus
                remote = self.launch.service(dep)
                token = self._tokens.get(remote.bus_name, False)
                beat = now - self._beats.get(remote.bus_name, -math.inf) < UNRESPONSIVE_AFTER_S
                if token and (cond == "started" or beat):
                    continue
                if now - s.pending_s > remote.healthy_timeout_s:
                    return f"{dep} (host {remote.host}) not on the bus within {remote.healthy_timeout_s:g} s"
                return None
            if cond == "started" and d.started_once:
                continue
            if cond == "healthy" and d.state == HEALTHY:
                continue
            if d.state in (FAILED, EXITED):
                return f"{dep} {state_name(d.state)}" + (f" ({d.reason})" if d.reason else "")
            if cond == "healthy" and d.state in RUNNING_STATES and now - d.spawned_s > d.spec.healthy_timeout_s:
                node = d.spec.bus_name
                if not self._tokens.get(node):
                    missing = f"no liveliness token {liveliness_key(node, self.launch.robot)}"
                else:
                    missing = (
                        f"no heartbeat from pid {d.pid} on {topic_key('heartbeat', self.launch.robot, service=node)}"
                    )
                return f"{dep} not healthy {d.spec.healthy_timeout_s:g} s after its start ({missing})"
            return None
        return ""

    def _step(self) -> None:
        now = time.monotonic()
        for name in self.order:
            s = self.services[name]
            if s.proc is not None:
                code = s.proc.poll()
                if code is not None:
                    self._on_exit(s, code)
                    continue
                token = self._tokens.get(s.spec.bus_name, False)
                fresh = now - s.last_beat_s < UNRESPONSIVE_AFTER_S
                if token and fresh:
                    if s.state != HEALTHY:
                        self.say(f"{s.name} healthy" + ("" if not s.healthy_once else " again"))
                    s.state, s.healthy_once = HEALTHY, True
                    if s.first_healthy_s is None:
                        s.first_healthy_s = now
                elif s.healthy_once:
                    if s.state != UNRESPONSIVE:
                        self.say(f"{s.name} unresponsive (no heartbeat for {UNRESPONSIVE_AFTER_S:g} s)")
                    s.state = UNRESPONSIVE
            elif s.state == BACKOFF and now >= s.restart_at_s:
                s.auto_restarts += 1
                self._spawn(s)
            elif s.state == PENDING:
                why = self._deps(s, now)
                if why == "":
                    self._spawn(s)
                elif why is not None:
                    s.state, s.reason = FAILED, f"not started: {why}"
                    self.say(f"{s.name} {s.reason}")

    def _open_gate(self, now: float) -> None:
        """Open the start gate once every service is healthy, has given up, or is past its healthy timeout, and the
        last one turned healthy ``GATE_SETTLE_S`` ago."""
        if self.gate_open_s is not None or self._node is None:
            return
        late = []
        for s in self.services.values():
            if s.first_healthy_s is not None or s.state in (FAILED, EXITED):
                continue
            if now - self.launch_s <= s.spec.healthy_timeout_s:
                return
            late.append(s.name)
        last_healthy_s = max((s.first_healthy_s for s in self.services.values() if s.first_healthy_s), default=0.0)
        if now - last_healthy_s < GATE_SETTLE_S:
            return
        self.gate_open_s = now
        self._node.set_state(OPEN_STATE)
        self._node.heartbeat(self.sim_tick, force=True)  # the sim steps on this beat
        took = ", ".join(f"{n} {v:.1f} s" for n, v in self.healthy_s().items())
        without = f"; without {', '.join(late)} (not healthy in time)" if late else ""
        self.say(f"start gate open {now - self.launch_s:.1f} s after launch ({took or 'no service'}){without}")

    def healthy_s(self) -> dict[str, float]:
        """Seconds from launch to each service's first healthy, of those that were."""
        return {
            n: round(s.first_healthy_s - self.launch_s, 2)
            for n in self.order
            if (s := self.services[n]).first_healthy_s is not None
        }

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        self._signals += 1
        if self._signals >= 2:
            self.console.line("launcher", f"{signal.Signals(signum).name} again: killing what is left")

    def run(self) -> Summary:
        """Start, supervise, stop; returns the summary. Raises LauncherError if the bus cannot be opened."""
        old: dict[signal.Signals, Callable | int | None] = {}
        in_main = threading.current_thread() is threading.main_thread()
        if in_main:
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                old[sig] = signal.signal(sig, self._on_signal)
        try:
            try:
                self._open_bus()
            except LauncherError as e:
                with contextlib.suppress(OSError, ValueError):
                    self._log.write(f"{time.strftime('%H:%M:%S')} {e}\n")
                raise
            self.say(
                f"run {self.run_id} on host {self.host}: robot {self.launch.robot}, hub {self.launch.hub}, "
                f"control {self.launch.control_of(self.host)}, logs {self.run_dir}"
            )
            for name, why in self.skipped.items():
                self.say(f"skipping {name}: {why}")
            if not self.services:
                self.say(f"warning: no service of {self.launch.path} runs on host {self.host}")
            deadline = math.inf if self.opt.duration_s is None else time.monotonic() + self.opt.duration_s
            while True:
                self._pump()
                self._step()
                self._open_gate(time.monotonic())
                for q in self._control.requests():
                    self._control.serve(q, self)
                if self._down_requested:
                    break
                assert self._node is not None
                self._node.heartbeat(self.sim_tick)
                if self._signals:
                    self.say("signal received: stopping")
                    break
                if time.monotonic() >= deadline:
                    self.say(f"duration {self.opt.duration_s:g} s reached: stopping")
                    break
                time.sleep(TICK_S)
        finally:
            try:
                self.down()  # idempotent; also after an exception
                self._close_bus()
            finally:
                for s in self.services.values():
                    if s.running():  # only when even SIGKILL did not help
                        _killpg(s.pid, signal.SIGKILL, quiet=True)
                for sig, handler in old.items():
                    signal.signal(sig, handler)
                self._log.close()
        return self.summary()

    def summary(self) -> Summary:
        services: dict[str, ServiceSummary] = {}
        for name in self.launch.names:
            if name in self.services:
                s = self.services[name]
                services[name] = ServiceSummary(state_name(s.state), s.restarts, s.exit_code, s.reason)
            elif name in self.skipped:
                services[name] = ServiceSummary(SKIPPED, 0, None, self.skipped[name])
        recording = Path(self.values["recording"])
        recorded = any(s.started_once for s in self._recorders) and recording.exists()
        return Summary(
            host=self.host,
            run_dir=self.run_dir,
            services=services,
            body=self.body.metrics(),
            recording=str(recording) if recorded else None,
            startup_s=None if self.gate_open_s is None else round(self.gate_open_s - self.launch_s, 2),
            healthy_s=self.healthy_s(),
        )


def _task_targets() -> np.ndarray | None:
    """The targets of the course ``cns up`` asked for (the environment the sim reads), or None."""
    scene = tasks.scene_from_env()
    return None if scene is None else np.asarray(scene.targets_m, dtype=float)


def _process_start_s() -> float:
    """Monotonic time this process started [s] (Linux: from /proc; elsewhere: now)."""
    now = time.monotonic()
    try:
        ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        age_s = time.clock_gettime(time.CLOCK_BOOTTIME) - ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return now
    return now - max(0.0, age_s)


def _in_group(pid: int, leader: int) -> bool:
    """True if ``pid`` is ``leader`` or in its process group (a child of a wrapper script)."""
    if pid == leader:
        return True
    try:
        return pid > 0 and os.getpgid(pid) == leader
    except (ProcessLookupError, PermissionError):
        return False


def _killpg(pid: int, sig: signal.Signals, quiet: bool = False) -> None:
    """Signal a child's process group (its session: start_new_session)."""
    if pid <= 0:
        return
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError):
        if not quiet:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, sig)
