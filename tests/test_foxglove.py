"""Foxglove (issue 18 item 3): the MuJoCo world as a SceneUpdate, and the foxglove service on a real bus seen by a
WebSocket client that speaks ``foxglove.sdk.v1`` and decodes with nothing but the advertised schemas."""

from __future__ import annotations

import asyncio
import base64
import json
import struct
import subprocess
import sys
import time
from typing import Any

import mujoco
import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

from schemas.body_state_pb2 import BodyState
from schemas.cpg_state_pb2 import CpgState
from schemas.depth_image_pb2 import DepthImage
from schemas.proprioception_pb2 import Proprioception
from services.constants import JOINT_NAMES, N_JOINTS
from services.robot.model import load_model
from services.viz.scene import frame_transforms, scene_update
from tests.service_bus import Bus, service
from tests.stack import free_port

websockets = pytest.importorskip("websockets")
from websockets.asyncio.client import connect  # noqa: E402

SUBPROTOCOL = "foxglove.sdk.v1"


def message_type(schema_name: str, descriptor_set: bytes) -> Any:
    """The protobuf class of ``schema_name`` built from a FileDescriptorSet alone (what a Foxglove client has)."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(descriptor_set)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


@pytest.mark.maths
def test_the_scene_draws_every_visual_geom_of_the_hexapod_in_its_body_frame() -> None:
    model = load_model("flat")
    scene = message_type("foxglove.SceneUpdate", scene_update(model).get_schema().data)
    msg = scene.FromString(scene_update(model).encode())
    geoms_per_body: dict[str, int] = {}
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        name = "world" if b == 0 else mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)
        geoms_per_body[name] = geoms_per_body.get(name, 0) + 1
    assert {e.frame_id for e in msg.entities} == set(geoms_per_body)
    capsules = int(np.sum(model.geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE))
    spheres = int(np.sum(model.geom_type == mujoco.mjtGeom.mjGEOM_SPHERE))
    assert capsules > 0
    assert sum(len(e.cylinders) for e in msg.entities) == capsules  # a capsule: a cylinder and two end spheres
    assert sum(len(e.spheres) for e in msg.entities) == spheres + 2 * capsules
    assert all(c.bottom_scale == 1.0 and c.top_scale == 1.0 for e in msg.entities for c in e.cylinders)
    assert all(e.frame_locked for e in msg.entities)


@pytest.mark.maths
def test_frame_transforms_are_the_bodies_world_poses_in_foxglove_quaternion_order() -> None:
    model = load_model("flat")
    data = mujoco.MjData(model)
    data.qpos[:7] = [0.3, -0.2, 0.25, np.cos(0.4), 0.0, 0.0, np.sin(0.4)]  # yawed by 0.8 rad
    mujoco.mj_kinematics(model, data)
    tf = frame_transforms(model, data, 123)
    cls = message_type("foxglove.FrameTransforms", tf.get_schema().data)
    msg = cls.FromString(tf.encode())
    assert len(msg.transforms) == model.nbody - 1
    for b, t in enumerate(msg.transforms, start=1):
        assert t.parent_frame_id == "world"
        np.testing.assert_allclose([t.translation.x, t.translation.y, t.translation.z], data.xpos[b], atol=1e-12)
        w, x, y, z = data.xquat[b]
        np.testing.assert_allclose([t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w], [x, y, z, w], atol=1e-12)


async def _client(url: str, want: dict[str, str], bus_traffic: Any, timeout_s: float = 30.0) -> dict[str, Any]:
    """Connect, wait for the channels of ``want`` (topic -> schema name) to be advertised, subscribe, and return the
    first decoded message of each, decoded with the advertised schema only."""
    out: dict[str, Any] = {}
    async with connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        channels: dict[int, dict[str, Any]] = {}
        subscribed: dict[int, str] = {}
        deadline = time.monotonic() + timeout_s
        while len(out) < len(want):
            assert time.monotonic() < deadline, f"seen {sorted(out)} of {sorted(want)}; advertised " + str(
                sorted(c["topic"] for c in channels.values())
            )
            bus_traffic()
            try:
                frame = await asyncio.wait_for(ws.recv(), 0.05)
            except TimeoutError:
                continue
            if isinstance(frame, str):
                op = json.loads(frame)
                if op.get("op") == "advertise":
                    for ch in op["channels"]:
                        channels[ch["id"]] = ch
                    new = [
                        {"id": cid, "channelId": cid}
                        for cid, ch in channels.items()
                        if ch["topic"] in want and cid not in subscribed
                    ]
                    for s in new:
                        subscribed[s["id"]] = channels[s["channelId"]]["topic"]
                    if new:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                continue
            assert frame[0] == 0x01, "a message data frame"
            (sub_id,) = struct.unpack_from("<I", frame, 1)
            ch = channels[sub_id]
            topic = ch["topic"]
            assert ch["encoding"] == "protobuf" and ch["schemaName"] == want[topic]
            cls = message_type(ch["schemaName"], base64.b64decode(ch["schema"]))
            out.setdefault(topic, cls.FromString(frame[1 + 4 + 8 :]))
    return out


@pytest.mark.service
def test_the_foxglove_service_serves_the_bus_in_3d_to_a_websocket_client_and_the_scene_to_a_late_joiner() -> None:
    bus = Bus("foxglove")
    port = free_port()
    prefix = f"cns/{bus.robot}"
    body = bus.node.output("body_state")
    depth = bus.node.output("depth")
    pose = [0.5, 0.1, 0.22, 1.0, 0.0, 0.0, 0.0]
    image = np.linspace(0.2, 3.0, 8 * 6, dtype="<f4").reshape(6, 8)
    tick = [0]

    def traffic() -> None:  # the test plays the sim and the camera
        tick[0] += 1
        body.put(BodyState(position=pose[:3], orientation=pose[3:]), tick[0])
        bus.out["proprioception"].put(Proprioception(joint_pos=[0.1 * i for i in range(N_JOINTS)]), tick[0])
        depth.put(
            DepthImage(width=8, height=6, encoding="32FC1", step=32, data=image.tobytes(), frame_id="head_depth"),
            tick[0],
        )

    with service(bus, "services.viz", "--port", str(port)):
        url = f"ws://127.0.0.1:{port}"
        want = {
            f"{prefix}/viz/scene": "foxglove.SceneUpdate",
            f"{prefix}/viz/tf": "foxglove.FrameTransforms",
            f"{prefix}/viz/depth": "foxglove.RawImage",
            f"{prefix}/viz/joints": "foxglove.JointStates",
            f"{prefix}/sim/body_state": "cns.v1.BodyState",
        }
        got = asyncio.run(_client(url, want, traffic))
        late = asyncio.run(_client(url, {f"{prefix}/viz/scene": "foxglove.SceneUpdate"}, traffic))
    scene = got[f"{prefix}/viz/scene"]
    assert {"world", "torso"} <= {e.frame_id for e in scene.entities}
    tf = {t.child_frame_id: t for t in got[f"{prefix}/viz/tf"].transforms}
    assert (tf["torso"].translation.x, tf["torso"].translation.y) == pytest.approx((0.5, 0.1))
    raw = got[f"{prefix}/viz/depth"]
    assert (raw.width, raw.height, raw.encoding, raw.step) == (8, 6, "32FC1", 32)
    np.testing.assert_array_equal(np.frombuffer(raw.data, "<f4").reshape(6, 8), image)
    joints = got[f"{prefix}/viz/joints"]
    assert [j.name for j in joints.joints] == list(JOINT_NAMES)
    assert got[f"{prefix}/sim/body_state"].position[0] == pytest.approx(0.5)
    assert len(late[f"{prefix}/viz/scene"].entities) == len(scene.entities)


def _record(bus: Bus, out: Any) -> None:
    """A 3-s recording of the test's sim publishing a pose and joint angles."""
    body = bus.node.output("body_state")
    with service(bus, "services.recorder", str(out), "--duration", "3") as proc:
        for i in range(100):
            body.put(BodyState(position=[0.1, 0.0, 0.2], orientation=[1.0, 0.0, 0.0, 0.0]), i)
            bus.out["proprioception"].put(Proprioception(joint_pos=[0.0] * N_JOINTS), i)
            time.sleep(0.01)
        assert proc.wait(timeout=30) == 0  # the duration ends it: the file is finished


@pytest.mark.service
def test_a_recording_carries_foxglove_types_beside_ours_and_replays_them_to_foxglove(tmp_path: Any) -> None:
    bus = Bus("recorder")
    out = tmp_path / "run.mcap"
    _record(bus, out)
    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        by_topic = {ch.topic: ch for ch in summary.channels.values()}
        scene_ch = by_topic[f"cns/{bus.robot}/viz/scene"]
        assert summary.schemas[scene_ch.schema_id].name == "foxglove.SceneUpdate"
        assert summary.schemas[by_topic[f"cns/{bus.robot}/viz/tf"].schema_id].name == "foxglove.FrameTransforms"
        assert summary.schemas[by_topic[f"cns/{bus.robot}/viz/log"].schema_id].name == "foxglove.Log"
        decoded = {}
        for schema, _channel, message in reader.iter_messages(topics=[f"cns/{bus.robot}/viz/tf"]):
            decoded = message_type(schema.name, schema.data).FromString(message.data)
            break
    torso = next(t for t in decoded.transforms if t.child_frame_id == "torso")
    assert torso.translation.x == pytest.approx(0.1)

    port = free_port()  # the replay, served to Foxglove as it plays (--force: the test's hub holds a sim token)
    replay = subprocess.Popen(
        [sys.executable, "-m", "services.cli", "replay", str(out), "--loop", "--force", "--foxglove", str(port)],
        env=bus.env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        prefix = f"cns/{bus.robot}"
        want = {f"{prefix}/viz/scene": "foxglove.SceneUpdate", f"{prefix}/viz/tf": "foxglove.FrameTransforms"}
        deadline = time.monotonic() + 30
        while True:  # the server listens once the replay has opened its session
            try:
                got = asyncio.run(_client(f"ws://127.0.0.1:{port}", want, lambda: None))
                break
            except OSError:
                assert replay.poll() is None and time.monotonic() < deadline, replay.stderr
                time.sleep(0.2)
    finally:
        replay.terminate()
        replay.communicate(timeout=30)
    tf = {t.child_frame_id: t for t in got[f"{prefix}/viz/tf"].transforms}
    assert tf["torso"].translation.x == pytest.approx(0.1)
    assert {"world", "torso"} <= {e.frame_id for e in got[f"{prefix}/viz/scene"].entities}


@pytest.mark.maths
def test_the_committed_layout_is_the_generated_one_and_names_topics_that_exist() -> None:
    from services.viz.layout import layout_json
    from tests.stack import ROOT

    committed = (ROOT / "docs" / "foxglove_layout.json").read_text()
    assert committed == layout_json(), "docs/foxglove_layout.json is stale: python -m services.viz.layout > it"
    text = json.dumps(json.loads(committed))
    for topic in ("cns/phage/viz/scene", "cns/phage/viz/depth", "cns/phage/viz/log", '\\"cns/phage/cpg/state\\".r[0]'):
        assert topic in text
    fields = {f.name for f in CpgState.DESCRIPTOR.fields}
    assert {"r", "phase", "morphology"} <= fields  # the plotted fields exist


@pytest.mark.maths
def test_the_per_tick_wire_bytes_decode_as_the_sdks_own_messages() -> None:
    from foxglove.messages import JointState, JointStates, Timestamp

    from services.viz.scene import body_frame
    from services.viz.wire import JointsWire, TransformsWire

    model = load_model("flat")
    data = mujoco.MjData(model)
    data.qpos[:7] = [0.3, -0.2, 0.25, np.cos(0.4), 0.1, 0.0, np.sin(0.4)]
    data.qpos[7:] = np.linspace(-1.0, 1.0, N_JOINTS)
    mujoco.mj_kinematics(model, data)
    t_ns = 1_765_000_000_123_456_789
    children = [body_frame(model, b) for b in range(1, model.nbody)]
    wire = TransformsWire("world", children).encode(data.xpos[1:], data.xquat[1:], t_ns)
    cls = message_type("foxglove.FrameTransforms", wire.get_schema().data)
    assert cls.FromString(wire.encode()) == cls.FromString(frame_transforms(model, data, t_ns).encode())

    q = np.linspace(-1.0, 1.0, N_JOINTS)
    stamp = Timestamp(sec=t_ns // 10**9, nsec=t_ns % 10**9)
    named = zip(JOINT_NAMES, q, strict=True)
    sdk = JointStates(timestamp=stamp, joints=[JointState(name=n, position=float(x)) for n, x in named])
    joints = JointsWire(JOINT_NAMES).encode(q, t_ns)
    cls = message_type("foxglove.JointStates", joints.get_schema().data)
    assert cls.FromString(joints.encode()) == cls.FromString(sdk.encode())
