"""The high level without a network: z and δm_p from the command line or the keyboard (teleop).

Publishes, on every high-level tick of the sim clock (``sim_tick % 120 == 0``, 1.67 Hz) and stamped
with it, the same two messages as the policy mode (``node.command_messages``): LateralCommand(δm_p,
‖z‖) and Skill(z). It runs under the service name ``high``, so the levels below treat it as the high
level (they keep its last z if it goes away).

δm_p from the command line is sent with every decision, and eq. (5) applies each message once: a
non-zero component keeps moving that morphology parameter by up to 2 % of its Table 1 range per
decision until the range clamps it. Zero (the default) keeps the shape.

Keyboard (``keyboard=True``, only with a terminal on stdin), one key press = one change:

| key              | effect                                                       |
|------------------|--------------------------------------------------------------|
| W / ↑, S / ↓     | ‖z‖ ± ``z_norm_step`` (0.1), within [0, 1]                   |
| A / ←, D / →     | direction of z ± ``z_angle_step_deg`` (15°), + = to the left |
| space            | ‖z‖ = 0 (stop)                                               |
| + / =, - / _     | w_y one eq. (5) step up / down at the next decision (δ_wy = ±1) |
| q                | quit (exit 0)                                                |

The current command is printed on one status line.
"""

from __future__ import annotations

import logging
import math
import os
import select
import sys
import termios
import tty
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field

import numpy as np

from schemas.heartbeat_pb2 import ServiceState
from services.bus.config import BusConfig
from services.bus.lifecycle import Stop, loop_state, stop_on_signals
from services.bus.node import Node
from services.constants import HIGH_PERIOD_TICKS
from services.cpg.morphology import MORPH_NAMES, N_MORPH
from services.high.node import publish_command
from services.mid.policy_io import DecisionGate

log = logging.getLogger("cns.high.commander")

WY_INDEX = MORPH_NAMES.index("wy")  # δm_p component of the width factor w_y
KEY_HELP = "keys: W/S or up/down |z| -/+, A/D or left/right turn z, space stop, +/- w_y step, q quit"
_ARROWS = {"\x1b[A": "w", "\x1b[B": "s", "\x1b[C": "d", "\x1b[D": "a"}


@dataclass(frozen=True)
class CommanderConfig:
    """Settings of the commander; built by ``services.high.__main__``."""

    z: tuple[float, float] = (0.5, 0.0)
    """skill z [-] to send (initial value with the keyboard), inside the unit disk"""
    delta_m_p: tuple[float, ...] = (0.0,) * N_MORPH
    """morphology increment δm_p [-] sent with every decision, order l, h, g_p, g_c, w_y, each in [-1, 1]"""
    keyboard: bool = False
    """teleop from the keyboard (needs a terminal on stdin)"""
    z_norm_step: float = 0.1
    """change of ‖z‖ [-] per W/S key press"""
    z_angle_step_deg: float = 15.0
    """change of the direction of z [deg] per A/D key press"""
    poll_period_s: float = 0.002
    """sleep between two polls of the inputs [s]"""
    sim_timeout_s: float = 0.5
    """no proprioception for this long [s]: the sim is absent, state WAITING"""
    catch_up: bool = True
    """decide on the first tick read of a period whose first tick was overwritten unread"""
    name: str = "high"
    """service name: the commander stands in for the high level"""
    bus: BusConfig = field(default_factory=BusConfig.from_env)
    """where the service sits on the bus"""

    def __post_init__(self) -> None:
        zx, zy = self.z
        if not (math.isfinite(zx) and math.isfinite(zy) and math.hypot(zx, zy) <= 1.0 + 1e-12):
            raise ValueError(f"z {self.z} must lie in the unit disk")
        if len(self.delta_m_p) != N_MORPH or not all(-1.0 <= d <= 1.0 for d in self.delta_m_p):
            raise ValueError(f"delta_m_p needs {N_MORPH} values in [-1, 1], got {self.delta_m_p}")


class Teleop:
    """The commanded z and δm_p, changed by key presses (table in the module docstring)."""

    def __init__(self, cfg: CommanderConfig) -> None:
        self.cfg = cfg
        self.z_norm = float(math.hypot(*cfg.z))
        self.heading_rad = float(math.atan2(cfg.z[1], cfg.z[0]))
        self.delta_m_p = np.asarray(cfg.delta_m_p, dtype=float)
        self.wy_presses = 0  # pending one-step w_y changes (+ up, - down) [-]

    @property
    def z(self) -> np.ndarray:
        return self.z_norm * np.array([math.cos(self.heading_rad), math.sin(self.heading_rad)])

    def key(self, k: str) -> bool:
        """Apply one key; False for quit."""
        k = _ARROWS.get(k, k.lower() if len(k) == 1 else k)
        step = math.radians(self.cfg.z_angle_step_deg)
        if k == "q":
            return False
        if k == "w":
            self.z_norm = min(1.0, round(self.z_norm + self.cfg.z_norm_step, 9))
        elif k == "s":
            self.z_norm = max(0.0, round(self.z_norm - self.cfg.z_norm_step, 9))
        elif k == "a":
            self.heading_rad = math.remainder(self.heading_rad + step, 2.0 * math.pi)
        elif k == "d":
            self.heading_rad = math.remainder(self.heading_rad - step, 2.0 * math.pi)
        elif k == " ":
            self.z_norm = 0.0
        elif k in ("+", "="):
            self.wy_presses += 1
        elif k in ("-", "_"):
            self.wy_presses -= 1
        return True

    def next_delta(self) -> np.ndarray:
        """δm_p of the next decision: the configured one, plus one pending w_y step."""
        d = self.delta_m_p.copy()
        if self.wy_presses:
            sign = 1 if self.wy_presses > 0 else -1
            d[WY_INDEX] = float(np.clip(d[WY_INDEX] + sign, -1.0, 1.0))
            self.wy_presses -= sign
        return d

    def status(self, tick: int) -> str:
        zx, zy = self.z
        wy = f" w_y steps pending {self.wy_presses:+d}" if self.wy_presses else ""
        return (
            f"z = ({zx:+.2f}, {zy:+.2f})  |z| {self.z_norm:.2f}  direction {math.degrees(self.heading_rad):+.0f} deg  "
            f"δm_p = {np.array2string(self.delta_m_p, precision=2)}{wy}  tick {tick}"
        )


def split_keys(data: str) -> list[str]:
    """Key presses of a chunk read from a terminal: arrow escape sequences stay whole."""
    keys, k = [], 0
    while k < len(data):
        if data.startswith("\x1b[", k) and k + 2 < len(data):
            keys.append(data[k : k + 3])
            k += 3
        else:
            keys.append(data[k])
            k += 1
    return keys


@contextmanager
def cbreak(fd: int) -> Iterator[None]:
    """The terminal in cbreak mode (keys arrive unbuffered, no echo) while the block runs."""
    old = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        yield
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, old)


def _read_keys(fd: int) -> list[str]:
    if not select.select([fd], [], [], 0.0)[0]:
        return []
    return split_keys(os.read(fd, 64).decode(errors="ignore"))


def main(cfg: CommanderConfig, stop: Stop | None = None) -> int:
    """Run the commander until SIGINT/SIGTERM, ``stop`` or the q key; exit code 0."""
    if cfg.keyboard and not sys.stdin.isatty():
        raise ValueError("keyboard teleop needs a terminal on stdin")
    teleop = Teleop(cfg)
    fd = sys.stdin.fileno() if cfg.keyboard else -1
    with stop_on_signals(stop) as stop_event, Node(cfg.name, cfg.bus) as node:
        prop_in = node.input("proprioception")
        lateral_out = node.output("lateral_command")
        skill_out = node.output("skill")
        gate = DecisionGate(HIGH_PERIOD_TICKS, catch_up=cfg.catch_up)
        tick = 0
        with cbreak(fd) if cfg.keyboard else nullcontext():
            if cfg.keyboard:
                print(KEY_HELP, flush=True)
                _show(teleop.status(tick))
            while not stop_event.is_set():
                if cfg.keyboard and (keys := _read_keys(fd)):
                    if not all(teleop.key(k) for k in keys):
                        break
                    _show(teleop.status(tick))
                if (prop := prop_in.poll()) is not None:
                    tick = prop.header.sim_tick
                    if gate.due(tick):
                        publish_command(lateral_out, skill_out, teleop.next_delta(), teleop.z, tick)
                        if cfg.keyboard:
                            _show(teleop.status(tick))
                node.set_state(loop_state(waiting=prop_in.age_s() > cfg.sim_timeout_s))
                node.heartbeat(tick)
                stop_event.wait(cfg.poll_period_s)
            if cfg.keyboard:
                print(file=sys.stdout, flush=True)
        node.set_state(ServiceState.SERVICE_STATE_STOPPING)
        node.heartbeat(tick, force=True)
    return 0


def _show(line: str) -> None:
    sys.stdout.write("\r\x1b[2K" + line)
    sys.stdout.flush()
