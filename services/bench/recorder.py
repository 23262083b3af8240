"""``cns bench recorder``: messages/s the recorder's sink writes to an MCAP file, in step and catching up.

The traffic of ``cns up`` for ``seconds`` of sim time, made of real payloads (``TRAFFIC``: the sim's proprioception,
body state and clock and the cpg's joint targets and CpgState at 200 Hz, the mid's commands at 16.67 Hz, the depth
image at 1.67 Hz, six services' heartbeats at 10 Hz), written through ``services.recorder.record.write_batch`` into
an unchunked file (the soak's recorder) as the recorder's loop would:

- ``in_step``: one sample per topic and pass (the recorder keeps up): every message with its Foxglove view;
- ``catching_up``: ``batch`` samples per topic and pass (a recorder behind by ``batch`` ticks, after a SIGSTOP or
  starved of CPU): every message, the 200 Hz views for the newest of each batch only (``DENSE_VIEWS``);
- ``no_view``: in step without the Foxglove view (``cns record --no-foxglove``).

``*_rtf``: messages/s over the stack's message rate: how many times faster than the stack sends it drains a
backlog. The three are measured in the same run, so their ratios hold on a machine whose speed swings.
"""

from __future__ import annotations

import io
import os
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from google.protobuf.message import Message
from mcap.writer import CompressionType, Writer

from schemas.body_state_pb2 import BodyState
from schemas.clock_pb2 import Clock, ClockMode
from schemas.cpg_command_pb2 import CpgCommand
from schemas.cpg_state_pb2 import CpgState
from schemas.depth_image_pb2 import DepthImage
from schemas.heartbeat_pb2 import Heartbeat, ServiceState
from schemas.joint_targets_pb2 import JointTargets
from schemas.proprioception_pb2 import Proprioception
from schemas.topics import key as topic_key
from schemas.topics import load_topics
from services.bus.node import stamp
from services.constants import CPG_DT_S, N_JOINTS, N_LEGS
from services.recorder.record import McapSink, write_batch
from services.viz.view import FoxgloveView

ROBOT = "bench"
SERVICES = ("sim", "cpg", "mid", "high", "camera", "recorder")
"""the heartbeats of the traffic"""
TRAFFIC: dict[str, int] = {
    "proprioception": 1,
    "body_state": 1,
    "clock": 1,
    "joint_targets": 1,
    "cpg_state": 1,
    "cpg_command": 12,
    "depth": 120,
    "heartbeat": 20,
}
"""topic -> every how many 5-ms ticks it is sent (``cns up``'s rates)"""


def _message(topic: str, tick: int, rng: np.random.Generator) -> Message:
    j, legs = rng.uniform(-1.0, 1.0, N_JOINTS).tolist(), rng.uniform(-1.0, 1.0, N_LEGS).tolist()
    if topic == "proprioception":
        return Proprioception(
            joint_pos=j, imu_quat=[1.0, 0.0, 0.0, 0.0], imu_gyro=[0.0] * 3, imu_accel=[0.0, 0.0, 9.81],
            foot_contact=[x > 0 for x in legs], foot_force=j,
        )  # fmt: skip
    if topic == "body_state":
        return BodyState(
            position=[0.001 * tick, 0.0, 0.08], orientation=[1.0, 0.0, 0.0, 0.0], linear_velocity=[0.2, 0.0, 0.0],
            angular_velocity=[0.0] * 3,
        )  # fmt: skip
    if topic == "clock":
        return Clock(sim_time_s=tick * CPG_DT_S, mode=ClockMode.CLOCK_MODE_REALTIME, dt_s=CPG_DT_S)
    if topic == "joint_targets":
        return JointTargets(position=j, ticks=1)
    if topic == "cpg_state":
        return CpgState(
            morphology=[0.06, 0.05, 0.03, 0.05, 1.3], omega_m=20.0, mu=legs, omega=legs, r=legs, r_dot=legs,
            theta=legs, alpha=legs, phase=legs,
        )  # fmt: skip
    if topic == "cpg_command":
        return CpgCommand(mu=legs, omega=legs)
    if topic == "depth":
        data = rng.uniform(0.1, 3.0, (64, 64)).astype(np.float32).tobytes()
        return DepthImage(width=64, height=64, encoding="32FC1", step=64 * 4, data=data, frame_id="head_depth")
    return Heartbeat(service="sim", state=ServiceState.SERVICE_STATE_RUNNING, pid=1, host="bench")


def traffic(seconds: float, seed: int = 0) -> list[tuple[str, str, bytes]]:
    """(topic name, key, payload) in send order for ``seconds`` of sim time."""
    rng = np.random.default_rng(seed)
    out: list[tuple[str, str, bytes]] = []
    for tick in range(round(seconds / CPG_DT_S)):
        for topic, every in TRAFFIC.items():
            if tick % every:
                continue
            if topic == "heartbeat":
                for s in SERVICES:
                    msg = stamp(_message(topic, tick, rng), tick)
                    out.append((topic, topic_key("heartbeat", ROBOT, service=s), msg.SerializeToString()))
            else:
                msg = stamp(_message(topic, tick, rng), tick)
                out.append((topic, topic_key(topic, ROBOT), msg.SerializeToString()))
    return out


def _write(msgs: list[tuple[str, str, bytes]], batch: int, view: bool, folder: Path) -> float:
    """Seconds to write ``msgs`` in passes of up to ``batch`` samples per topic."""
    table = load_topics()
    path = folder / f"bench-{batch}-{int(view)}.mcap"
    with open(path, "wb") as f:
        writer = Writer(io.BufferedWriter(f.raw, buffer_size=1), use_chunking=False, compression=CompressionType.NONE)
        writer.start(profile="", library="cns bench")
        sink = McapSink(writer, FoxgloveView.for_world({}) if view else None, ROBOT)
        passes: list[dict[str, list[tuple[str, bytes]]]] = []  # per pass: topic -> its batch
        per_topic: dict[str, int] = {}
        for topic, key_expr, payload in msgs:
            k = per_topic.get(topic, 0)
            per_topic[topic] = k + 1
            while len(passes) <= k // batch:
                passes.append({})
            passes[k // batch].setdefault(topic, []).append((key_expr, payload))
        t0 = time.perf_counter()
        for p in passes:
            for topic, samples in p.items():
                write_batch(sink, table[topic], samples)
        dt = time.perf_counter() - t0
        writer.finish()
    path.unlink()
    return dt


def bench_recorder(seconds: float = 10.0, batch: int = 200) -> dict[str, object]:
    """The three measurements of the module docstring, one run."""
    msgs = traffic(seconds)
    rate = len(msgs) / seconds  # the stack's messages per second of sim time
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        _write(msgs[: len(msgs) // 10], 1, True, folder)  # warm-up: schemas, the view's model
        times = {
            "in_step": _write(msgs, 1, True, folder),
            "catching_up": _write(msgs, batch, True, folder),
            "no_view": _write(msgs, 1, False, folder),
        }
    out: dict[str, object] = {"messages": len(msgs), "stack_msg_per_s": round(rate, 1), "batch": batch}
    for name, dt in times.items():
        out[f"{name}_msg_per_s"] = round(len(msgs) / dt)
        out[f"{name}_rtf"] = round(len(msgs) / dt / rate, 1)
    out["catching_up_vs_in_step"] = round(times["in_step"] / times["catching_up"], 2)
    return out
