"""``cns soak``: the stack on flat ground, hurt at random for minutes, then checked (issue 18, docs/soak.md).

    result = soak(SoakConfig(minutes=2.0, seed=0))   # progress on stderr
    print(json.dumps(result.to_json())); sys.exit(result.exit_code)

1. ``cns up services/launcher/soak.yaml`` as a child process, on free loopback ports and a robot name of its own (it
   meets no other stack): sim, cpg, mid, the commander as high (z along the torso: the robot walks the whole soak on
   plain flat ground), camera and an ``--unchunked`` recorder that writes a new file per life into the soak's folder
   and is started again whatever ended it. The soak waits until every service is healthy.
2. Faults for ``minutes``, through the launcher's control (``LauncherClient``), one at a time, from
   ``random.Random(seed)``: waits between two faults are exponential with mean ``mean_gap_s``; each fault picks a
   service uniformly among cpg, mid, high, camera and recorder, and a kind uniformly among SIGKILL (the restart policy
   brings it back), SIGSTOP then SIGCONT after a pause uniform in ``pause_s``, and restart (``cns restart``: TERM,
   then a new process). The last ``quiet_s`` have no fault. A fault on a service that is not running (in its restart
   backoff) is refused by the launcher and counted as ``refused``.
3. Checks: every service healthy again within ``back_timeout_s``; the robot never fell (the launcher's episode of the
   sim's body_state: torso height and tilt, ``runtime.falls``); after ``cns down``, the recording check of
   ``services.soak.check`` on every recorder file (killed ones through ``recover``): no message lost while a recorder
   was up.

The exit code is 1 when the robot fell, a service did not come back or a message was lost (2: it could not run).
"""

from __future__ import annotations

import json
import math
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from services.bus.config import free_loopback_endpoint
from services.bus.node import now_ns
from services.launcher.client import LauncherClient, LauncherRefused, LauncherUnreachable, ServiceStatus
from services.launcher.config import PACKAGE_ROOT
from services.soak import check as rec_check

SOAK_FILE = "soak.yaml"
"""the soak's launch file, beside default.yaml in services/launcher"""
FAULT_SERVICES = ("cpg", "mid", "high", "camera", "recorder")
"""the services the soak hurts (the sim is the hub and the robot's body: not hurt)"""
KINDS = ("kill", "stop", "restart")
"""SIGKILL; SIGSTOP then SIGCONT after a pause; cns restart"""
CONTROL_TIMEOUT_S = 30.0
"""how long a fault's signal request may wait for the launcher's answer [s]: the cli's 5 s ended a soak beside two
trainings (load average 12), where a launcher busy restarting a service answered later"""
STARTUP_TIMEOUT_S = 240.0
"""the stack must be healthy this long after launch [s] (torch and MuJoCo load on a busy machine)"""
DOWN_TIMEOUT_S = 120.0
"""how long ``cns down`` may take [s]"""


class SoakError(RuntimeError):
    """The soak cannot run (the stack did not start, the launcher went away); one line, exit code 2."""


@dataclass(frozen=True)
class SoakConfig:
    """Settings of one soak."""

    minutes: float = 2.0
    """length of the fault phase [min], from the moment every service is healthy"""
    seed: int = 0
    """seed of the fault schedule (times, services, kinds, pauses)"""
    mean_gap_s: float = 8.0
    """mean of the exponential wait between two faults [s]"""
    pause_s: tuple[float, float] = (0.5, 3.0)
    """range of the SIGSTOP pause before SIGCONT [s], uniform"""
    quiet_s: float = 10.0
    """no fault in the last seconds of the fault phase [s]"""
    back_timeout_s: float = 90.0
    """every service must be healthy again this long after the fault phase [s] (restart backoffs double)"""
    out: Path | None = None
    """the soak's folder (recordings, logs); default runs/soak-<YYYYmmdd-HHMMSS>"""
    progress: Callable[[str], None] = field(default=lambda line: print(f"soak: {line}", file=sys.stderr, flush=True))
    """where progress lines go"""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.minutes) and self.minutes > 0):
            raise ValueError(f"minutes must be > 0, got {self.minutes}")
        lo, hi = self.pause_s
        if not 0 < lo <= hi:
            raise ValueError(f"pause range must be 0 < low <= high, got {self.pause_s}")
        if self.mean_gap_s <= 0:
            raise ValueError(f"mean gap must be > 0 s, got {self.mean_gap_s}")


@dataclass(frozen=True)
class Fault:
    """One fault the soak tried."""

    at_ns: int
    """monotonic time of the request [ns] (the clock of every header on this host)"""
    service: str
    kind: str
    """kill, stop or restart"""
    pause_s: float = 0.0
    """stop: seconds until SIGCONT"""
    cont_ns: int = 0
    """stop: monotonic time of the SIGCONT request [ns]"""
    refused: str = ""
    """why the launcher did not carry it out ("" when it did)"""


@dataclass
class SoakResult:
    """What a soak saw."""

    config: SoakConfig
    folder: Path
    faults: list[Fault]
    not_back: list[str]
    """services not healthy at the end"""
    fell: bool | None
    """the robot fell at least once (None: no body_state)"""
    recording: rec_check.CheckResult
    files: list[dict[str, object]]
    unreadable: list[str]
    """recorder files that did not open, even through recover"""
    duration_s: float
    """wall time of the whole soak [s]"""
    launcher: dict[str, object] = field(default_factory=dict)
    """``cns up --json``'s summary"""

    @property
    def ok(self) -> bool:
        return self.fell is False and not self.not_back and self.recording.lost == 0 and not self.unreadable

    @property
    def exit_code(self) -> int:
        return 0 if self.ok else 1

    def to_json(self) -> dict[str, object]:
        by_kind: dict[str, int] = dict.fromkeys(KINDS, 0)
        by_service: dict[str, dict[str, int]] = {s: dict.fromkeys(KINDS, 0) for s in FAULT_SERVICES}
        for f in self.faults:
            if not f.refused:
                by_kind[f.kind] += 1
                by_service[f.service][f.kind] += 1
        r = self.recording
        return {
            "ok": self.ok,
            "minutes": self.config.minutes,
            "seed": self.config.seed,
            "faults": sum(by_kind.values()),
            "faults_by_kind": by_kind,
            "faults_by_service": by_service,
            "faults_refused": sum(1 for f in self.faults if f.refused),
            "fell": self.fell,
            "falls": int(bool(self.fell)),
            "services_not_back": self.not_back,
            "lost_messages": r.lost,
            "lost_by_key": r.lost_by_key,
            "gaps": r.gaps,
            "gap_list": r.gap_list,
            "in_flight": r.in_flight,
            "settling": r.settling,
            "unseen_head": r.unseen_head,
            "expected_messages": r.expected,
            "recorded_messages": r.recorded,
            "recorder_downtime_s": r.recorder_downtime_s,
            "recorder_tail_lag_s": r.tail_lag_s,
            "in_flight_window_s": rec_check.IN_FLIGHT_S,
            "settle_window_s": rec_check.SETTLE_S,
            "route_max_s": rec_check.ROUTE_MAX_S,
            "files": self.files,
            "unreadable_files": self.unreadable,
            "distance_m": self.launcher.get("distance_m"),
            "folder": str(self.folder),
            "duration_s": round(self.duration_s, 1),
        }


def _folder(out: Path | None) -> Path:
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        return out
    base = PACKAGE_ROOT / "runs" / time.strftime("soak-%Y%m%d-%H%M%S")
    for i in range(100):
        d = base if i == 0 else base.with_name(f"{base.name}-{i}")
        try:
            d.mkdir(parents=True)
        except FileExistsError:
            continue
        return d
    raise SoakError(f"cannot make a folder {base}")


class _Stack:
    """``cns up soak.yaml`` as a child on a private bus, and a launcher client for it."""

    def __init__(self, folder: Path) -> None:
        self.robot = f"soak{os.getpid()}"
        self.hub, self.control = free_loopback_endpoint(), free_loopback_endpoint()
        env = {
            **os.environ,
            "CNS_ROBOT": self.robot,
            "CNS_ZENOH_HUB": self.hub,
            "CNS_LAUNCHER_CONTROL": self.control,
            "CNS_ZENOH_CONNECT": "",
            "CNS_SOAK_DIR": str(folder),
        }
        launch = resources.files("services.launcher") / SOAK_FILE
        self.log = (folder / "launcher.log").open("w", encoding="utf-8")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "services.launcher", "up", str(launch), "--json"],
            cwd=PACKAGE_ROOT,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=self.log,
            text=True,
        )
        self.client: LauncherClient | None = None

    def connect(self, timeout_s: float) -> LauncherClient:
        end = time.monotonic() + timeout_s
        while self.client is None:
            self._alive()
            try:
                self.client = LauncherClient(self.robot, self.hub, (self.control,))
                self.client.ps(timeout_s=5.0)
            except LauncherUnreachable:
                if self.client is not None:
                    self.client.close()
                    self.client = None
                if time.monotonic() > end:
                    raise SoakError(f"no launcher answered within {timeout_s:g} s (see {self.log.name})") from None
        return self.client

    def _alive(self) -> None:
        if self.proc.poll() is not None:
            raise SoakError(f"the launcher exited with code {self.proc.returncode} (see {self.log.name})")

    def ps(self) -> list[ServiceStatus]:
        self._alive()
        assert self.client is not None
        return self.client.ps()

    def wait_healthy(self, names: tuple[str, ...], timeout_s: float) -> list[str]:
        """Wait until every named service is healthy; those that are not after ``timeout_s``."""
        end = time.monotonic() + timeout_s
        while True:
            try:
                rows = {r.name: r.state for r in self.ps()}
            except LauncherUnreachable:
                rows = {}
            missing = [n for n in names if rows.get(n) != "healthy"]
            if not missing or time.monotonic() > end:
                return missing
            time.sleep(0.5)

    def down(self) -> dict[str, object]:
        """``cns down``; the launcher's JSON summary."""
        if self.client is not None:
            try:
                self.client.down(DOWN_TIMEOUT_S)
            except (LauncherUnreachable, LauncherRefused):
                self.proc.send_signal(signal.SIGINT)
            self.client.close()
            self.client = None
        elif self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            out, _ = self.proc.communicate(timeout=DOWN_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
        self.log.close()
        lines = [ln for ln in (out or "").splitlines() if ln.startswith("{")]
        return json.loads(lines[-1]) if lines else {}


def _inject(stack: _Stack, cfg: SoakConfig, t0_s: float) -> list[Fault]:
    """The fault phase (module docstring, 2)."""
    rng = random.Random(cfg.seed)
    client = stack.client
    assert client is not None
    end_s = t0_s + cfg.minutes * 60.0 - cfg.quiet_s
    faults: list[Fault] = []
    next_s = t0_s
    while True:
        next_s += rng.expovariate(1.0 / cfg.mean_gap_s)
        service, kind, pause_s = rng.choice(FAULT_SERVICES), rng.choice(KINDS), rng.uniform(*cfg.pause_s)
        if next_s > end_s:
            return faults
        time.sleep(max(0.0, next_s - time.monotonic()))
        stack._alive()
        at_ns, refused, cont_ns = now_ns(), "", 0
        try:
            if kind == "kill":
                client.kill(service, "KILL", CONTROL_TIMEOUT_S)
            elif kind == "stop":
                client.kill(service, "STOP", CONTROL_TIMEOUT_S)
                time.sleep(pause_s)
                cont_ns = now_ns()
                client.kill(service, "CONT", CONTROL_TIMEOUT_S)
            else:
                client.restart(service)
        except LauncherRefused as e:
            refused = str(e)
        except LauncherUnreachable as e:
            raise SoakError(f"the launcher did not answer: {e}") from None
        fault = Fault(at_ns, service, kind, pause_s if kind == "stop" else 0.0, cont_ns, refused)
        faults.append(fault)
        what = f"{kind} {service}" + (f" ({pause_s:.1f} s)" if kind == "stop" else "")
        cfg.progress(f"{time.monotonic() - t0_s:6.1f} s  {what}" + (f": refused ({refused})" if refused else ""))


def _recording(folder: Path, faults: list[Fault], down_ns: int) -> tuple[rec_check.CheckResult, list[dict], list[str]]:
    """The recording check over every recorder file of the soak (module docstring, 3)."""
    paths = sorted(p for p in folder.glob("cns_*.mcap") if not p.name.endswith(".recovered.mcap"))
    lives, unreadable = [], []
    for p in paths:
        try:
            lives.append(rec_check.read_life(p))
        except rec_check.RecorderError as e:
            unreadable.append(str(e))
    lives.sort(key=lambda life: (life.ready_ns is None, life.ready_ns or 0))
    ends = sorted(
        f.at_ns for f in faults if f.service == "recorder" and f.kind in ("kill", "restart") and not f.refused
    )
    stops = [(f.at_ns, f.cont_ns) for f in faults if f.service == "recorder" and f.kind == "stop" and not f.refused]
    for i, life in enumerate(lives):
        if life.ready_ns is None:
            continue
        nxt = next((x.ready_ns for x in lives[i + 1 :] if x.ready_ns is not None), None)
        after = [t for t in ends if t > life.ready_ns and (nxt is None or t < nxt)]
        life.end_ns = after[0] if after else (down_ns if nxt is None else None)
        life.pauses = [(a, b) for a, b in stops if life.ready_ns < a < (life.end_ns or life.last_ns)]
    files = [
        {
            "file": life.path.name,
            "messages": life.messages,
            "complete": life.complete,
            "recovered": not life.complete,
            "up_s": round(sum(b - a for a, b in life.up()) / 1e9, 1),
        }
        for life in lives
    ]
    frozen: dict[str, list[tuple[int, int]]] = {}
    for f in faults:  # a stopped publisher sends nothing: its unseen messages were sent outside these windows
        if f.kind == "stop" and not f.refused and f.cont_ns:
            frozen.setdefault(f.service, []).append((f.at_ns, f.cont_ns))
    return rec_check.check(lives, frozen=frozen), files, unreadable


def soak(cfg: SoakConfig) -> SoakResult:
    """Run one soak (module docstring); SoakError if the stack cannot be started or reached."""
    started_s = time.monotonic()
    folder = _folder(cfg.out)
    cfg.progress(f"folder {folder}; starting the stack")
    stack = _Stack(folder)
    faults: list[Fault] = []
    not_back: list[str] = []
    names = ("sim", *FAULT_SERVICES)
    try:
        stack.connect(STARTUP_TIMEOUT_S)
        missing = stack.wait_healthy(names, STARTUP_TIMEOUT_S)
        if missing:
            raise SoakError(f"not healthy {STARTUP_TIMEOUT_S:g} s after launch: {', '.join(missing)}")
        t0_s = time.monotonic()
        cfg.progress(f"stack healthy after {t0_s - started_s:.0f} s; faults for {cfg.minutes:g} min (seed {cfg.seed})")
        faults = _inject(stack, cfg, t0_s)
        time.sleep(max(0.0, t0_s + cfg.minutes * 60.0 - time.monotonic()))
        cfg.progress(f"{len(faults)} faults; waiting for every service to be healthy")
        not_back = stack.wait_healthy(names, cfg.back_timeout_s)
        if not_back:
            cfg.progress(f"not back after {cfg.back_timeout_s:g} s: {', '.join(not_back)}")
    finally:
        down_ns = now_ns()
        cfg.progress("cns down")
        summary = stack.down()
    cfg.progress("checking the recordings")
    recording, files, unreadable = _recording(folder, faults, down_ns)
    fell = summary.get("fell")
    return SoakResult(
        config=cfg,
        folder=folder,
        faults=faults,
        not_back=not_back,
        fell=None if fell is None else bool(fell),
        recording=recording,
        files=files,
        unreadable=unreadable,
        duration_s=time.monotonic() - started_s,
        launcher=summary,
    )
