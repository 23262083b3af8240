"""The high-level service running the depth-image student (Methods, second stage; eq. (19)–(20)), 1.67 Hz.

``python -m services.high --student PATH``. On each tick with ``sim_tick % 120 == 0`` the service waits (up to
``StudentNodeConfig.depth_wait_s``; in lockstep, known from the sim's Clock however late it comes, as long as a
camera seen before lives, ``PeerWatch.alive(lockstep=True)``, and up to ``lockstep_depth_wait_s`` for a camera not
seen yet: the sim stands at the tick meanwhile, so the image is the one of the tick) for a ``depth`` image rendered
at that tick or later, builds s exactly as the
teacher does (``proprio_vector`` of the tick's Proprioception and the latest CpgState, clipped: ``clip_proprio``, the
first 34 values of the teacher's observation), computes â^h with ``StudentPilot`` (the
student's own headings d̂ and its heading memory, no privileged input; the memory starts again when the sim's tick
goes back) and publishes it like the teacher (``node.publish_decision``:
LateralCommand and Skill, stamped with the tick).

No privileged terrain: of ``PrivilegedTerrain`` the service reads only ``final_reached``, the rest at the goal
(docs/high.md, "Rest at the goal"): once it is set, every decision is the teacher's rest command (``REST_ACTION``
with the rest flag), with or without an image. When the sim publishes terrain the decision also waits for the
terrain of its tick (within the same ``depth_wait_s``; in lockstep while the sim lives), so the rest starts on the
tick it does in process; a sim that publishes none is not waited for.

Degradation (brief §4; docs/bus.md, row "camera"): when no image of the tick arrived within ``depth_wait_s`` the
newest image is used if it is at most ``depth_stale_s`` old (realtime; in lockstep only the image of the tick);
otherwise (the camera is lost or hung) the service
holds its last decision as the teacher holds without terrain (``node.publish_hold``: the last z and ‖z‖ again,
δm_p = 0), state DEGRADED, and the robot walks on. Before its first decision there is nothing to hold.
"""

from __future__ import annotations

import logging
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from schemas.cpg_state_pb2 import CpgState
from schemas.depth_image_pb2 import DepthImage
from schemas.heartbeat_pb2 import ServiceState
from schemas.privileged_terrain_pb2 import PrivilegedTerrain
from schemas.proprioception_pb2 import Proprioception
from services.bus.config import BusConfig
from services.bus.lifecycle import Stop, loop_state, stop_on_signals
from services.bus.node import Node, is_lockstep
from services.camera.image import decode_depth
from services.constants import HIGH_PERIOD_TICKS
from services.cpg.rules import CPG_STATE_RULES
from services.high.node import publish_decision, publish_hold, repeat_decision
from services.high.policy_io import REST_ACTION
from services.high.student import StudentPilot, load_student
from services.learning.checkpoint import CheckpointError
from services.mid.policy_io import DecisionGate, clip_proprio, proprio_vector

log = logging.getLogger("cns.high")

CAMERA = "camera"
"""the camera service's name on the bus (liveliness token, heartbeat key)"""


@dataclass(frozen=True)
class StudentNodeConfig:
    """Settings of the high service running the student; built by ``services.high.__main__``."""

    student: Path
    """student checkpoint (level "student", ``services.high.student.save_student``)"""
    depth_wait_s: float = 0.25
    """longest wait [s] after a decision tick's proprioception for an image of that tick or later (10 Hz camera)"""
    depth_stale_s: float = 0.5
    """an image older than this [s] at the decision is not used: the camera is lost, hold the last decision"""
    lockstep_depth_wait_s: float = 5.0
    """in lockstep: longest wait [s] for the image of the decision tick from a camera not seen alive yet (a camera
    seen alive is waited for while it lives)"""
    poll_period_s: float = 0.002
    """sleep between two polls of the inputs [s]"""
    sim_timeout_s: float = 0.5
    """no proprioception for this long [s]: the sim is absent, state WAITING"""
    catch_up: bool = True
    """realtime: decide on the first tick read of a period whose first tick was overwritten unread, and on the first
    tick read after a start (``DecisionGate``)"""
    torch_threads: int = 1
    """torch intra-op threads"""
    name: str = "high"
    """service name: liveliness token and heartbeat key"""
    bus: BusConfig = field(default_factory=BusConfig.from_env)
    """where the service sits on the bus"""

    def __post_init__(self) -> None:
        for name in ("depth_wait_s", "depth_stale_s", "lockstep_depth_wait_s", "poll_period_s", "sim_timeout_s"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.torch_threads < 1:
            raise ValueError(f"torch_threads must be >= 1, got {self.torch_threads}")


def same_period(a_tick: int, b_tick: int) -> bool:
    """Whether two sim ticks fall in one high-level period (120 ticks)."""
    return a_tick // HIGH_PERIOD_TICKS == b_tick // HIGH_PERIOD_TICKS


def decide(pilot: StudentPilot, prop: Proprioception, cpg_state: CpgState | None, image: DepthImage) -> np.ndarray:
    """â^h (7,) of one decision from its proprioception, the latest CpgState and a depth image; ValueError for an
    image the camera did not encode (``decode_depth``) or of another size than the student's (memory untouched)."""
    depth_m = decode_depth(image)
    if depth_m.shape != pilot.net.cfg.image_hw:
        hw = pilot.net.cfg.image_hw
        raise ValueError(f"depth image {depth_m.shape[0]} x {depth_m.shape[1]}, the student expects {hw}")
    s = clip_proprio(proprio_vector(prop, cpg_state))
    action, _ = pilot(depth_m[None], s[None])
    return action[0]


def main(cfg: StudentNodeConfig, stop: Stop | None = None) -> int:
    """Run the student until SIGINT/SIGTERM (or ``stop``); exit code 0, or 2 (one line) for a bad checkpoint."""
    torch.set_num_threads(cfg.torch_threads)
    try:
        net, _ = load_student(cfg.student)
    except CheckpointError as e:
        print(f"high: {e}", file=sys.stderr)
        return 2
    log.info("loaded student %s: images %d x %d", cfg.student, *net.cfg.image_hw)
    pilot = StudentPilot(net, 1)
    last_decided_tick = -1
    with stop_on_signals(stop) as stop_event, Node(cfg.name, cfg.bus) as node:
        prop_in = node.input("proprioception")
        cpg_in = node.input("cpg_state", rules=CPG_STATE_RULES)
        depth_in = node.input("depth")
        terrain_in = node.input("privileged_terrain")  # final_reached only
        clock_in = node.input("clock")
        peers = node.watch()  # the camera's liveliness: in lockstep, stop waiting for a lost camera
        lateral_out = node.output("lateral_command")
        skill_out = node.output("skill")
        gate = DecisionGate(HIGH_PERIOD_TICKS, catch_up=cfg.catch_up)
        pending: tuple[Proprioception, float, bool] | None = None  # (tick's message, since [s], lockstep)
        last_z: np.ndarray | None = None
        holding, resting, error, tick = False, False, "", 0
        camera_seen = False  # alive once: only then is its absence a loss
        while not stop_event.is_set():
            cpg_in.poll()
            depth_in.poll()
            terrain_in.poll()
            clock_in.poll()
            peers.poll()  # every loop: its heartbeat channel is a bounded FIFO
            if (prop := prop_in.poll()) is not None:
                tick = prop.header.sim_tick
                if gate.due(tick, lockstep=is_lockstep(clock_in)):
                    pending = (prop, time.monotonic(), False)
            if pending is not None:
                prop, since_s, lockstep = pending
                # looked at again while waiting: the sim's first Clock may come after its first proprioception
                lockstep = lockstep or is_lockstep(clock_in)
                pending = (prop, since_s, lockstep)
                t = prop.header.sim_tick
                image: DepthImage | None = depth_in.latest
                terrain: PrivilegedTerrain | None = terrain_in.latest
                # an image of this period's decision tick or later (a late decision: the image of the tick it missed)
                image_ready = image is not None and image.header.sim_tick >= t - t % HIGH_PERIOD_TICKS
                terrain_ready = terrain is None or same_period(terrain.header.sim_tick, t)
                camera_seen |= peers.alive(CAMERA)
                if lockstep:  # each input waited for while it can still come
                    image_can_come = (
                        peers.alive(CAMERA, lockstep=True)
                        if camera_seen
                        else time.monotonic() < since_s + cfg.lockstep_depth_wait_s
                    )
                    done = (image_ready or not image_can_come) and (
                        terrain_ready or not peers.alive("sim", lockstep=True)
                    )
                else:
                    done = (image_ready and terrain_ready) or time.monotonic() > since_s + cfg.depth_wait_s
                if done and clock_in.latest is not None:  # the sim's first Clock says which mode this is
                    pending = None
                    resting |= terrain is not None and terrain.final_reached  # at the goal: rest from now on
                    recent = not lockstep and depth_in.age_s() <= cfg.depth_stale_s
                    usable = image is not None and (image_ready or recent)
                    decided = False
                    if t < last_decided_tick:  # the sim started again: a new episode
                        pilot.reset()
                    last_decided_tick = t
                    if resting or usable:
                        try:
                            action = (
                                REST_ACTION if resting or image is None else decide(pilot, prop, cpg_in.latest, image)
                            )
                            last_z = publish_decision(lateral_out, skill_out, action, t, resting)
                            decided, error = True, ""
                        except ValueError as e:
                            error = f"tick {t}: {e}"
                            log.error("holding: %s", error)
                    holding = not decided
                    if holding:  # camera lost: the last decision again (z, ‖z‖), shape kept
                        publish_hold(lateral_out, skill_out, last_z, t, resting)
            elif prop_in.latest is not None and is_lockstep(clock_in):  # the sim still stands at the decided tick
                repeat_decision(lateral_out, skill_out, prop_in.latest.header.sim_tick)
            waiting = prop_in.age_s() > cfg.sim_timeout_s
            node.set_state(loop_state(error, waiting, degraded=holding), error)
            node.heartbeat(tick)
            stop_event.wait(cfg.poll_period_s)
        node.set_state(ServiceState.SERVICE_STATE_STOPPING)
        node.heartbeat(tick, force=True)
    return 0
