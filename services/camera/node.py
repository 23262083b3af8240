"""The camera service: renders the head depth camera of its own copy of the scene at 10 Hz of wall time, and in
realtime also at once for the first body state of each high-level decision period (the image the student waits
for: from the decision tick or a tick after it, not up to 0.1 s later); in
lockstep, once per decision tick (t % 120 == 0) from that tick's body state and joint angles, and nothing between,
so that the image and the noise drawn for it are those of the in-process rollout (``RobotCameras``); the same image
again every 0.1 s while the sim stands at that tick (a high level that joins late gets it, as the sim's tick).

    python -m services.camera [--hz 10] [--renderer raycast|gl] [--width 64 --height 64]

Inputs (latest value, validated by the bus layer): ``body_state`` (torso pose, required) and
``proprioception`` (joint angles, so legs that swing into view are drawn where they are). Output:
``depth`` (``DepthImage``, 32FC1, little-endian float32 rows, step = width * 4, frame "head_depth"),
stamped with the sim tick of the body state it was rendered from.

World: the course the sim plays (``tasks.scene_from_env``: the same ``CNS_TASK*`` / ``CNS_TERRAIN*`` variables,
so the same seeded targets), with the marker posts at its targets (``services.sim.markers``); flat ground
without posts otherwise.

States: WAITING while there is no fresh body state (before the sim's first message, or when the sim is
lost: nothing is published); RUNNING while rendering; DEGRADED while rendering without fresh joint
angles (legs drawn at the ``home`` keyframe). A heartbeat goes out every loop (10 Hz); SIGINT and
SIGTERM end the loop, and the process exits 0.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from schemas.body_state_pb2 import BodyState
from schemas.depth_image_pb2 import DepthImage
from schemas.heartbeat_pb2 import ServiceState
from schemas.proprioception_pb2 import Proprioception
from services.bus.config import BusConfig
from services.bus.lifecycle import Stop, stop_on_signals
from services.bus.node import Input, Node, Output, is_lockstep
from services.camera.depth import (
    RENDERERS,
    CameraConfig,
    DepthNoise,
    NoiseConfig,
    RendererKind,
    camera_model,
    make_renderer,
)
from services.camera.image import ENCODING
from services.constants import HIGH_PERIOD_TICKS
from services.robot.initial import reset_to_home
from services.robot.model import SCENES, model_index
from services.sim.markers import place_markers_home
from services.sim.tasks import scene_from_env

log = logging.getLogger("cns.camera")

SERVICE = "camera"
_LOOP_SLEEP_MAX_S = 0.02  # longest sleep of the loop: inputs are polled and signals seen at >= 50 Hz
_LOCKSTEP_POLL_S = 0.001  # lockstep: the sim waits for the decision's image, so look often
DECISION_FRAME_TICKS = 8
"""realtime: a body state within this many ticks after a decision tick (t % 120 == 0) gets its image at once (the
student's input), and this many ticks before one the loop wakes with every body state to see it come"""


@dataclass(frozen=True)
class CameraServiceConfig:
    """Settings of the camera process."""

    hz: float = 10.0
    """frame rate [Hz] of wall time (design brief §1)"""
    renderer: RendererKind = "raycast"
    """'raycast' (mj_multiRay, no GL; the default, see docs/camera.md) or 'gl' (needs MUJOCO_GL=egl)"""
    camera: CameraConfig = field(default_factory=CameraConfig)
    """camera geometry, resolution and range"""
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    """sensor noise on the published image (off by default)"""
    scene: str = "flat"
    """scene of services/robot/model.SCENES that the camera's own copy of the world loads"""
    stale_after_s: float = 1.0
    """a body state older than this [s] means the sim is lost: stop publishing, state WAITING"""
    bus: BusConfig = field(default_factory=BusConfig.from_env)
    """where the service sits on the bus (CNS_ZENOH_HUB, CNS_ROBOT, ...)"""
    max_frames: int | None = None
    """stop after this many published frames (tests, benchmarks); None = run until a signal"""

    def __post_init__(self) -> None:
        if not self.hz > 0.0:
            raise ValueError(f"hz must be > 0, got {self.hz}")
        if not self.stale_after_s > 0.0:
            raise ValueError(f"stale_after_s must be > 0, got {self.stale_after_s}")
        if self.scene not in SCENES:
            raise ValueError(f"unknown scene {self.scene!r}; known scenes: {', '.join(SCENES)}")
        if self.renderer not in RENDERERS:
            raise ValueError(f"unknown renderer {self.renderer!r}; known: {', '.join(RENDERERS)}")
        if self.max_frames is not None and self.max_frames < 1:
            raise ValueError(f"max_frames must be >= 1 or None, got {self.max_frames}")


class DepthCamera:
    """The camera's world: its own model with the head camera, a renderer and the robot's latest pose."""

    def __init__(self, cfg: CameraServiceConfig) -> None:
        self.cfg = cfg
        world = scene_from_env()  # the course the sim plays (cns up --task/--terrain), else flat ground
        self.model = camera_model(cfg.scene, cfg.camera, spec=None if world is None else world.spec())
        if world is not None:
            place_markers_home(self.model, world.targets_m)  # the posts at the episode's targets, as in the sim
        self.index = model_index(self.model)
        self.data = mujoco.MjData(self.model)
        reset_to_home(self.model, self.data)  # legs at the neutral stance
        self.home_joint_pos_rad = self.data.qpos[self.index.joint_qpos].copy()
        self.renderer = make_renderer(cfg.renderer, self.model, cfg.camera)
        self.noise = DepthNoise(cfg.noise, cfg.camera)

    def set_pose(self, body: BodyState, joint_pos_rad: np.ndarray | None) -> None:
        """Torso pose from a body state; joint angles (actuator order) or the home stance if None."""
        q = self.data.qpos
        root = self.index.root_qpos
        q[root.start : root.start + 3] = body.position
        q[root.start + 3 : root.stop] = body.orientation
        q[self.index.joint_qpos] = self.home_joint_pos_rad if joint_pos_rad is None else joint_pos_rad

    def render(self) -> np.ndarray:
        """Depth image (H, W) float32 [m] at the pose set last, noise applied."""
        return self.noise(self.renderer.render(self.data))

    def message(self, depth_m: np.ndarray, sim_tick: int) -> DepthImage:
        """A DepthImage of a (H, W) depth image; the header is stamped on put."""
        h, w = depth_m.shape
        msg = DepthImage(
            width=w,
            height=h,
            encoding=ENCODING,
            step=w * 4,
            data=np.ascontiguousarray(depth_m, dtype="<f4").tobytes(),
            frame_id=self.cfg.camera.name,
        )
        sim_time_ns = sim_tick * round(self.model.opt.timestep * 1e9)
        msg.timestamp.seconds, msg.timestamp.nanos = divmod(sim_time_ns, 1_000_000_000)
        return msg

    def close(self) -> None:
        self.renderer.close()


def main(cfg: CameraServiceConfig, stop: Stop | None = None) -> int:
    """Run the camera service until SIGINT/SIGTERM, ``stop`` or ``cfg.max_frames``; exit code 0."""
    camera = DepthCamera(cfg)  # before the session: loading the model and a GL context take a while
    try:
        with stop_on_signals(stop) as stop_event, Node(SERVICE, cfg.bus) as node:
            _loop(node, camera, cfg, stop_event)
    finally:
        camera.close()
    return 0


def _decision_frame(body: BodyState | None, prop: Proprioception | None, last_tick: int) -> bool:
    """Lockstep: whether the latest body state and proprioception are both of a new decision tick (the sim stands
    there until the high level has decided, so this is the image the student waits for)."""
    if body is None or prop is None:
        return False
    t = body.header.sim_tick
    return t % HIGH_PERIOD_TICKS == 0 and t != last_tick and prop.header.sim_tick == t


def _publish_frame(
    camera: DepthCamera, body: BodyState, prop_in: Input, depth_out: Output, sim_tick: int, stale_s: float
) -> bool:
    """Render and publish the image of ``body`` with the latest joint angles (the home stance when they are older
    than ``stale_s``); whether the joint angles were fresh."""
    prop: Proprioception | None = prop_in.latest
    fresh_joints = prop is not None and prop_in.age_s() <= stale_s
    camera.set_pose(body, np.asarray(prop.joint_pos) if fresh_joints and prop is not None else None)
    depth_out.put(camera.message(camera.render(), sim_tick), sim_tick)
    return fresh_joints


def _loop(node: Node, camera: DepthCamera, cfg: CameraServiceConfig, stop: Stop) -> None:
    body_in = node.input("body_state")
    prop_in = node.input("proprioception")
    clock_in = node.input("clock")
    depth_out = node.output("depth")
    node.set_state(ServiceState.SERVICE_STATE_WAITING)
    node.heartbeat(0, force=True)
    period_s = 1.0 / cfg.hz
    next_frame_s = time.monotonic()
    sim_tick, frames, last_decision_tick = 0, 0, -1
    last_decision_period = -1  # realtime: the high-level period whose decision image went out
    while not stop.is_set():
        body_in.poll()  # every loop, so that garbage is counted as it comes
        prop_in.poll()
        clock_in.poll()
        body: BodyState | None = body_in.latest
        if body is not None:
            sim_tick = body.header.sim_tick
        if is_lockstep(clock_in):  # the image of each decision tick, nothing between
            prop_now: Proprioception | None = prop_in.latest
            if body is not None and prop_now is not None and _decision_frame(body, prop_now, last_decision_tick):
                camera.set_pose(body, np.asarray(prop_now.joint_pos))
                depth_out.put(camera.message(camera.render(), sim_tick), sim_tick)
                frames, last_decision_tick = frames + 1, sim_tick
                node.set_state(ServiceState.SERVICE_STATE_RUNNING)
            else:  # the sim still stands at the image's tick: again every 0.1 s, a late high level gets it too
                depth_out.repeat(sim_tick)
            node.heartbeat(sim_tick)
            if cfg.max_frames is not None and frames >= cfg.max_frames:
                break
            stop.wait(_LOCKSTEP_POLL_S)
            next_frame_s = time.monotonic()
            continue
        now_s = time.monotonic()
        period = sim_tick // HIGH_PERIOD_TICKS
        fresh_body = body is not None and body_in.age_s() <= cfg.stale_after_s
        decision_frame = period != last_decision_period and sim_tick % HIGH_PERIOD_TICKS < DECISION_FRAME_TICKS
        if body is not None and fresh_body and decision_frame:
            # realtime: the image of the high level's decision tick (or the first tick after it the loop saw) at
            # once, not at the next 10 Hz frame: the student waits for it, and in process it is that tick's
            _publish_frame(camera, body, prop_in, depth_out, sim_tick, cfg.stale_after_s)
            frames, last_decision_period = frames + 1, period
            next_frame_s = now_s + period_s  # the 10 Hz stream goes on from this frame
        elif now_s >= next_frame_s:
            next_frame_s += period_s
            if next_frame_s < now_s:  # fell behind (slow render, suspended): skip, do not burst
                next_frame_s = now_s + period_s
            if body is None or not fresh_body:
                node.set_state(ServiceState.SERVICE_STATE_WAITING)
            else:
                fresh_joints = _publish_frame(camera, body, prop_in, depth_out, sim_tick, cfg.stale_after_s)
                frames += 1
                node.set_state(
                    ServiceState.SERVICE_STATE_RUNNING if fresh_joints else ServiceState.SERVICE_STATE_DEGRADED
                )
        node.heartbeat(sim_tick)
        if cfg.max_frames is not None and frames >= cfg.max_frames:
            break
        sleep_s = min(_LOOP_SLEEP_MAX_S, max(0.0, next_frame_s - time.monotonic()))
        if HIGH_PERIOD_TICKS - sim_tick % HIGH_PERIOD_TICKS <= DECISION_FRAME_TICKS:
            body_in.wait(sleep_s)  # a decision tick is near: wake with each body state (200 Hz)
        else:
            stop.wait(sleep_s)
    node.set_state(ServiceState.SERVICE_STATE_STOPPING)
    node.heartbeat(sim_tick, force=True)
