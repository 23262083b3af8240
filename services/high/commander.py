"""The high level without a network: z and δm_p from the command line or the keyboard (teleop).

Publishes, on every high-level tick of the sim clock (``sim_tick % 120 == 0``, 1.67 Hz) and stamped
with it, the same two messages as the policy mode (``node.command_messages``): LateralCommand(δm_p,
‖z‖) and Skill(z). It runs under the service name ``high``, so the levels below treat it as the high
level (they keep its last z if it goes away).

δm_p from the command line is sent with every decision, and eq. (5) applies each message once: a
non-zero component keeps moving that morphology parameter by up to 2 % of its Table 1 range per
decision until the range clamps it. Zero (the default) keeps the shape.

Keyboard (``keyboard=True``, only with a terminal on stdin), one key press = one change, in the robot's terms:

| key              | effect                                                                        |
|------------------|-------------------------------------------------------------------------------|
| W / ↑, S / ↓     | walk forward / backward along the path                                        |
| A / ←, D / →     | turn the path ``turn_step_deg`` (15°) to the left / right                     |
| + / =, - / _     | faster / slower: ‖z‖ ± ``z_norm_step`` (0.1), within [0, 1]                   |
| ] , [            | wider / narrower stance: w_y one eq. (5) step up / down at the next decision  |
| space            | stop (‖z‖ = 0; W or S walks on at the last speed)                             |
| q                | quit (exit 0)                                                                 |

The path is a direction in the world; at each decision the commander turns it into a skill z through the mid
policy's measured map from z's direction to where the robot then walks (``scripted.calibrate``: each unit skill
run for 4 s from a torso facing +x, measured from 1 s on; once at start, on ``mid_checkpoint``, a few seconds),
read for the path's direction relative to the torso's mean yaw since the last decision, plus an integral of that
error (``STEER_GAIN``, bounded by ``STEER_MAX_RAD``; the map is measured from a fresh start, a walking robot
turns less): a steering law, since this mid policy's skills walk along the torso and differ in how fast they turn
it (turning z by 135° turned the path by about 45°; every skill walks forward, so "backward" turns the robot
around). Without the map (no mid checkpoint) z points along the path.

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
from typing import TYPE_CHECKING

import numpy as np

from schemas.heartbeat_pb2 import ServiceState
from services.bus.config import BusConfig
from services.bus.lifecycle import Stop, loop_state, stop_on_signals
from services.bus.node import Node, is_lockstep
from services.constants import HIGH_PERIOD_TICKS
from services.cpg.morphology import MORPH_NAMES, N_MORPH
from services.high.node import publish_command, repeat_decision
from services.mid.policy_io import DecisionGate
from services.robot.frames import yaw_from_quat

if TYPE_CHECKING:
    from services.high.scripted import Calibration

log = logging.getLogger("cns.high.commander")

WY_INDEX = MORPH_NAMES.index("wy")  # δm_p component of the width factor w_y
KEY_HELP = (
    "keys: W/S or up/down forward/back, A/D or left/right turn, +/- faster/slower, ]/[ wider/narrower, "
    "space stop, q quit"
)
STEER_GAIN = 0.3  # integral gain of the steering [rad per rad of error per decision]
STEER_MAX_RAD = math.radians(60.0)  # bound of the integral term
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
    """change of ‖z‖ [-] per +/- key press"""
    turn_step_deg: float = 15.0
    """turn of the path [deg] per A/D key press"""
    mid_checkpoint: str = "checkpoints/mid/policy.pt"
    """keyboard: the mid policy whose z -> walking-direction map turns the path into z (empty: z along the path)"""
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
    """The commanded path, speed and shape, changed by key presses (table in the module docstring)."""

    def __init__(self, cfg: CommanderConfig, skill_map: Calibration | None = None) -> None:
        self.cfg = cfg
        self.skill_map = skill_map
        self.z_norm = float(math.hypot(*cfg.z))
        self.last_z_norm = self.z_norm or 0.5  # what W or S walks on at after a stop
        self.path_rad = 0.0  # the path's direction in the world [rad], + = to the left
        self.backward = False
        self.delta_m_p = np.asarray(cfg.delta_m_p, dtype=float)
        self.wy_presses = 0  # pending one-step w_y changes (+ wider, - narrower) [-]
        self._yaw_sum = 0j  # sum of unit vectors of the yaw readings since the last decision
        self._correction_rad = 0.0  # integral of the steering error [rad]

    def observe_yaw(self, yaw_rad: float) -> None:
        """One torso yaw reading [rad] (IMU): the gait rocks the torso's yaw by tens of degrees within a stride, so
        a decision steers by the circular mean of the readings since the last one."""
        self._yaw_sum += complex(math.cos(yaw_rad), math.sin(yaw_rad))

    def z_for(self, yaw_rad: float | None = None) -> np.ndarray:
        """z (2,) that walks the robot along the path (backward: against), steering by the mean torso yaw since the
        last decision (``observe_yaw``), or by ``yaw_rad`` [rad] when given; starts a new mean."""
        if yaw_rad is None:
            yaw_rad = math.atan2(self._yaw_sum.imag, self._yaw_sum.real) if self._yaw_sum else 0.0
        self._yaw_sum = 0j
        walk = math.remainder(self.path_rad + (math.pi if self.backward else 0.0) - yaw_rad, 2.0 * math.pi)
        if self.skill_map is None:
            beta = walk
        else:  # the map's direction plus an integral of the error: the map is measured from a fresh start
            self._correction_rad = float(
                np.clip(self._correction_rad + STEER_GAIN * walk, -STEER_MAX_RAD, STEER_MAX_RAD)
            )
            beta = float(self.skill_map.z_angle_for(np.array([walk + self._correction_rad]))[0])
        return self.z_norm * np.array([math.cos(beta), math.sin(beta)])

    def key(self, k: str) -> bool:
        """Apply one key; False for quit."""
        k = _ARROWS.get(k, k.lower() if len(k) == 1 else k)
        if k == "q":
            return False
        if k in ("w", "s"):
            self.backward = k == "s"
            if self.z_norm == 0.0:
                self.z_norm = self.last_z_norm
        elif k == "a":
            self.path_rad = math.remainder(self.path_rad + math.radians(self.cfg.turn_step_deg), 2.0 * math.pi)
        elif k == "d":
            self.path_rad = math.remainder(self.path_rad - math.radians(self.cfg.turn_step_deg), 2.0 * math.pi)
        elif k in ("+", "="):
            self.z_norm = min(1.0, round(self.z_norm + self.cfg.z_norm_step, 9))
        elif k in ("-", "_"):
            self.z_norm = max(0.0, round(self.z_norm - self.cfg.z_norm_step, 9))
        elif k == " ":
            self.last_z_norm, self.z_norm = (self.z_norm or self.last_z_norm), 0.0
        elif k == "]":
            self.wy_presses += 1
        elif k == "[":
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
        way = "backward" if self.backward else "forward"
        wy = f"  w_y steps pending {self.wy_presses:+d}" if self.wy_presses else ""
        return (
            f"{way}, path {math.degrees(self.path_rad):+.0f} deg, speed |z| {self.z_norm:.2f}  "
            f"δm_p = {np.array2string(self.delta_m_p, precision=2)}{wy}  tick {tick}"
        )


def skill_map(cfg: CommanderConfig) -> Calibration | None:
    """The z -> walking-direction map of ``cfg.mid_checkpoint`` (None without one): where each unit skill takes a
    robot that starts facing +x over 3 s (``scripted.calibrate``, frame "world")."""
    if not cfg.mid_checkpoint:
        return None
    from services.high.scripted import calibration_for
    from services.learning.checkpoint import load_policy
    from services.mid.policy_io import MID_SPEC

    print("measuring the mid policy's skill directions (16 skills, 4 s in process) ...", flush=True)
    return calibration_for(load_policy(cfg.mid_checkpoint, MID_SPEC))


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
    teleop = Teleop(cfg, skill_map(cfg) if cfg.keyboard else None)
    fd = sys.stdin.fileno() if cfg.keyboard else -1
    with stop_on_signals(stop) as stop_event, Node(cfg.name, cfg.bus) as node:
        prop_in = node.input("proprioception")
        clock_in = node.input("clock")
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
                    if cfg.keyboard:  # the torso's yaw, for the steering of the next decision
                        teleop.observe_yaw(float(yaw_from_quat(np.asarray(prop.imu_quat)[None])[0]))
                    if gate.due(tick, lockstep=is_lockstep(clock_in)):
                        z = teleop.z_for() if cfg.keyboard else np.asarray(cfg.z)
                        publish_command(lateral_out, skill_out, teleop.next_delta(), z, tick)
                        if cfg.keyboard:
                            _show(teleop.status(tick))
                clock_in.poll()
                if prop_in.latest is not None and is_lockstep(clock_in):  # the sim still stands at the decided tick
                    repeat_decision(lateral_out, skill_out, prop_in.latest.header.sim_tick)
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
