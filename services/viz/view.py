"""What the bus shows in Foxglove: our messages in, Foxglove's well-known messages out (issue 18 item 3).

    view = FoxgloveView.for_world(os.environ, robot="phage")   # the world the sim plays (WORLD_ENV)
    for topic, msg in view.on_message("body_state", body_state_msg, t_ns): ...
    view.scene(t_ns)                                            # the robot and terrain, once (and to late joiners)

Topics (``cns/<robot>/viz/...``, beside the bus keys they come from):

| topic | schema | from |
|---|---|---|
| ``viz/scene`` | ``foxglove.SceneUpdate`` | the MuJoCo model of the run's world (services.viz.scene) |
| ``viz/tf`` | ``foxglove.FrameTransforms`` | world -> every body per ``body_state`` (200 Hz), latest joint angles |
| ``viz/joints`` | ``foxglove.JointStates`` | ``proprioception.joint_pos`` by joint name (200 Hz) |
| ``viz/depth`` | ``foxglove.RawImage`` | ``camera/depth`` (32FC1 [m], frame ``head_depth``) |
| ``viz/log`` | ``foxglove.Log`` | every service's heartbeat: a line when its state or its last error changes |

The oscillator's r, φ and the m_p shape are plotted straight from our own ``cpg/state`` protobuf channel
(docs/foxglove.md has the layout). One converter serves the recorder (written into the MCAP file), ``cns up
--foxglove`` and ``cns replay --foxglove`` (live over foxglove-sdk's WebSocket server).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numpy as np
from foxglove import Schema
from foxglove.messages import Log, LogLevel, RawImage, SceneUpdate
from google.protobuf.message import Message

from schemas.heartbeat_pb2 import Heartbeat, ServiceState
from services.constants import JOINT_NAMES, N_JOINTS
from services.robot.model import ModelIndex, load_model, model_index
from services.viz.scene import WORLD_FRAME, body_frame, scene_update, timestamp
from services.viz.wire import JointsWire, TransformsWire

SCENE, TF, JOINTS, DEPTH, LOG = "viz/scene", "viz/tf", "viz/joints", "viz/depth", "viz/log"
VIZ_TOPICS = (SCENE, TF, JOINTS, DEPTH, LOG)
_LEVEL = {
    ServiceState.SERVICE_STATE_ERROR: LogLevel.Error,
    ServiceState.SERVICE_STATE_DEGRADED: LogLevel.Warning,
}


class FoxgloveMessage(Protocol):
    """A message of ``foxglove.messages``: its protobuf bytes and its well-known schema."""

    def encode(self) -> bytes: ...

    def get_schema(self) -> Schema: ...


def viz_key(prefix: str, robot: str, topic: str) -> str:
    """The full Foxglove topic, e.g. ``cns/phage/viz/tf``."""
    return f"{prefix}/{robot}/{topic}"


@dataclass
class FoxgloveView:
    """Converts the bus messages of one robot into Foxglove messages; keeps the latest pose and joint angles."""

    model: mujoco.MjModel
    index: ModelIndex = field(init=False)
    data: mujoco.MjData = field(init=False)
    joints_rad: np.ndarray = field(init=False)
    _last_state: dict[str, tuple[int, str]] = field(default_factory=dict)
    _scene: SceneUpdate | None = None

    def __post_init__(self) -> None:
        self.index = model_index(self.model)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_kinematics(self.model, self.data)
        self.joints_rad = self.data.qpos[self.index.joint_qpos].copy()
        self._tf = TransformsWire(WORLD_FRAME, [body_frame(self.model, b) for b in range(1, self.model.nbody)])
        self._joints = JointsWire(JOINT_NAMES)

    @classmethod
    def for_world(cls, environ: Mapping[str, str]) -> FoxgloveView:
        """The view of the world the sim builds from the same ``WORLD_ENV`` variables (flat ground if none)."""
        from services.sim.tasks import scene_from_env

        scene = scene_from_env(environ)
        return cls(load_model("flat") if scene is None else scene.model())

    def scene(self, t_ns: int) -> SceneUpdate:
        """The robot and the terrain (built once; only its stamp is of no use to Foxglove: frames are locked)."""
        if self._scene is None:
            self._scene = scene_update(self.model, t_ns)
        return self._scene

    def on_message(self, topic: str, msg: Message, t_ns: int, service: str = "") -> list[tuple[str, FoxgloveMessage]]:
        """The Foxglove messages one bus message gives (topic names of schemas/topics.yaml; ``service``: the
        heartbeat's sender); [] for topics with no Foxglove view."""
        out: list[tuple[str, FoxgloveMessage]] = []
        if topic == "body_state":
            if self._scene is None:  # once, with the first pose (Foxglove's player backfills it when seeking)
                out.append((SCENE, self.scene(t_ns)))
            pose = np.asarray(msg.position[:3], dtype=np.float64), np.asarray(msg.orientation[:4], dtype=np.float64)
            if len(pose[0]) == 3 and len(pose[1]) == 4:
                self.data.qpos[self.index.root_qpos] = np.concatenate(pose)
                self.data.qpos[self.index.joint_qpos] = self.joints_rad
                mujoco.mj_kinematics(self.model, self.data)
                out.append((TF, self._tf.encode(self.data.xpos[1:], self.data.xquat[1:], t_ns)))
        elif topic == "proprioception":
            if len(msg.joint_pos) == N_JOINTS:
                self.joints_rad = np.asarray(msg.joint_pos, dtype=np.float64)
                out.append((JOINTS, self._joints.encode(self.joints_rad, t_ns)))
        elif topic == "depth":
            out.append(
                (
                    DEPTH,
                    RawImage(
                        timestamp=timestamp(t_ns),
                        frame_id=msg.frame_id,
                        width=msg.width,
                        height=msg.height,
                        encoding=msg.encoding,
                        step=msg.step,
                        data=msg.data,
                    ),
                )
            )
        elif topic == "heartbeat" and isinstance(msg, Heartbeat):
            log = self._log_line(msg, t_ns, service or msg.service)
            if log is not None:
                out.append((LOG, log))
        return out

    def _log_line(self, beat: Heartbeat, t_ns: int, service: str) -> Log | None:
        """A ``foxglove.Log`` when a service's state or last error changed since its previous heartbeat."""
        now = (int(beat.state), beat.last_error)
        if self._last_state.get(service) == now:
            return None
        self._last_state[service] = now
        state = ServiceState.Name(beat.state).removeprefix("SERVICE_STATE_").lower()
        text = f"{state} (pid {beat.pid} on {beat.host})" + (f": {beat.last_error}" if beat.last_error else "")
        level = _LEVEL.get(beat.state, LogLevel.Info)
        return Log(timestamp=timestamp(t_ns), level=level, message=text, name=service)
