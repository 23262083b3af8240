"""What ``cns up`` prints at exit: each service's end, the body's episode (``runtime.episode``), the recording."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from schemas.body_state_pb2 import BodyState
from services.constants import CPG_DT_S
from services.runtime.episode import Episode

UP_METRICS = ("distance_m", "forward_m", "fell", "success", "time_to_goal_s")
"""the episode measurements ``cns up`` reports (success and time to goal on a task course only)"""


class BodyTrack:
    """The sim robot's ``Episode`` from its ``body_state`` messages; the first one starts it."""

    def __init__(self, targets_m: np.ndarray | None = None) -> None:
        self.targets_m = targets_m
        """(2, 2) world xy [m] of the course's targets; None: no task, no success metrics"""
        self.episode: Episode | None = None
        self.start_tick = 0
        """sim tick of the first body state"""

    def update(self, msg: BodyState) -> None:
        xyz, quat = np.array([msg.position], dtype=float), np.array([msg.orientation], dtype=float)
        if self.episode is None:
            self.start_tick = int(msg.header.sim_tick)
            self.episode = Episode(0.0, xyz, quat, self.targets_m, ends=False)  # the sim plays on
        self.episode.update((msg.header.sim_tick - self.start_tick) * CPG_DT_S, xyz, quat)  # since the first sample

    def metrics(self) -> dict[str, object]:
        """``UP_METRICS`` of the robot; None (success False) before the first body state."""
        if self.episode is None:
            out: dict[str, object] = {"distance_m": None, "forward_m": None, "fell": None}
            return out if self.targets_m is None else {**out, "success": False, "time_to_goal_s": None}
        m = self.episode.metrics(goal_digits=2)  # the summary's time to goal in 0.01 s
        return {k: m[k] for k in UP_METRICS if k in m}


@dataclass(frozen=True)
class ServiceSummary:
    """How one service ended."""

    state: str
    """state name (``exited``, ``failed``, ... or ``skipped``)"""
    restarts: int
    """restarts during the run [-]"""
    exit_code: int | None
    """last exit code; negative: killed by that signal; None: never exited"""
    reason: str = ""
    """why it was skipped or failed"""


@dataclass(frozen=True)
class Summary:
    """What ``cns up`` prints at exit."""

    host: str
    run_dir: Path
    services: dict[str, ServiceSummary]
    body: dict[str, object]
    recording: str | None
    startup_s: float | None = None
    """seconds from launch to the start gate's opening; None: it never opened"""
    healthy_s: dict[str, float] = field(default_factory=dict)
    """seconds from launch to each service's first healthy (those that were)"""

    @property
    def failed(self) -> tuple[str, ...]:
        return tuple(n for n, s in self.services.items() if s.state == "failed")

    def to_json(self) -> dict[str, object]:
        """The ``cns up --json`` object; a skipped or failed service says why (``reason``)."""
        services: dict[str, object] = {}
        for n, s in self.services.items():
            row: dict[str, object] = {"state": s.state, "restarts": s.restarts}
            if s.reason:
                row["reason"] = s.reason
            services[n] = row
        return {
            **self.body,
            "services": services,
            "recording": self.recording,
            "startup_s": self.startup_s,
            "healthy_s": self.healthy_s,
        }

    def format(self) -> str:
        """A table for people."""
        width = max([len(n) for n in self.services] + [7])
        rows = [f"{'SERVICE':<{width}}  {'STATE':<12}  RESTARTS  EXIT  NOTE"]
        for n, s in self.services.items():
            code = "" if s.exit_code is None else str(s.exit_code)
            rows.append(f"{n:<{width}}  {s.state:<12}  {s.restarts:>8}  {code:>4}  {s.reason}")
        b = self.body
        if b["distance_m"] is None:
            rows.append("body: no body_state received")
        else:
            rows.append(f"body: distance {b['distance_m']} m, forward {b['forward_m']} m, fell {b['fell']}")
        if "success" in b:
            when = f" after {b['time_to_goal_s']} s" if b["success"] else ""
            rows.append(f"task: final target {'reached' + when if b['success'] else 'not reached'}")
        took = ", ".join(f"{n} {v} s" for n, v in self.healthy_s.items())
        gate = "never opened" if self.startup_s is None else f"{self.startup_s} s after launch"
        rows.append(f"start gate: {gate}" + (f" (healthy: {took})" if took else ""))
        rows.append(f"recording: {self.recording or 'none'}")
        rows.append(f"logs: {self.run_dir}")
        return "\n".join(rows)
