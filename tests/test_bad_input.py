"""Bad input on every key (brief §3): garbage bytes, wrong message types, NaN/inf, out-of-range
values and wrong array sizes. No service exits, nothing reaches an actuator, the robot keeps
walking, and the heartbeats count the drops."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import zenoh

from schemas import message_class
from schemas.heartbeat_pb2 import Heartbeat
from schemas.topics import key, load_topics
from services.bus.node import stamp
from services.constants import CPG_DT_S
from tests.stack import Stack, wait_for

pytestmark = pytest.mark.stack


def _garbage_for(cls_name: str) -> list[bytes]:
    """Payloads that must all be rejected by a receiver of ``cls_name``."""
    cls = message_class(cls_name)
    out = [b"\xff\xfe\x00garbage", bytes(range(256)), b"\x0a\x05\x08"]  # undecodable / truncated
    out.append(cls().SerializeToString())  # no header at all
    for fd in cls.DESCRIPTOR.fields:
        if fd.name == "header":
            continue
        if fd.type in (fd.TYPE_DOUBLE, fd.TYPE_FLOAT):
            for bad in (math.nan, math.inf, -math.inf, 1e9):
                m = stamp(cls(), 1)
                if fd.is_repeated:
                    getattr(m, fd.name).extend([bad] * 18)  # bad value and (mostly) wrong size
                    out.append(m.SerializeToString())
                    m2 = stamp(cls(), 1)
                    getattr(m2, fd.name).extend([0.0] * 7)  # wrong size only
                    out.append(m2.SerializeToString())
                else:
                    setattr(m, fd.name, bad)
                    out.append(m.SerializeToString())
    other = message_class("Heartbeat" if cls_name != "Heartbeat" else "Clock")
    out.append(stamp(other(service="x") if other is Heartbeat else other(), 1).SerializeToString())
    return out


def test_spray_every_key_robot_keeps_walking() -> None:
    table = load_topics()
    with Stack() as st:
        body = st.probe.input("body_state")
        beats = st.probe.session.declare_subscriber(key("heartbeat", service="*"), zenoh.handlers.FifoChannel(4096))
        st.start("sim")
        st.start("cpg")
        st.wait_alive("sim")
        st.wait_alive("cpg")
        wait_for(lambda: body.poll() and body.latest.header.sim_tick > 200, 30, "the robot to start walking")
        x0, tick0 = body.latest.position[0], body.latest.header.sim_tick
        pubs = {}
        for t in table:
            if t.pattern != "pub" or t.placeholders:
                continue
            pubs[t.name] = (st.probe.session.declare_publisher(key(t.name)), _garbage_for(t.message))
        end = time.monotonic() + 3.0
        sent = 0
        while time.monotonic() < end:
            for pub, payloads in pubs.values():
                pub.put(payloads[sent % len(payloads)])
            sent += 1
            time.sleep(0.002)  # the spray's send rate, not a wait
        dropped: dict[str, dict[str, int]] = {}

        def counted() -> bool:
            while (s := beats.try_recv()) is not None:
                hb = Heartbeat()
                hb.ParseFromString(s.payload.to_bytes())
                if hb.service in ("sim", "cpg"):
                    dropped[hb.service] = dict(hb.dropped)
            return dropped.get("sim", {}).get("joint_targets", 0) > 50 and dropped.get("cpg", {}).get("clock", 0) > 50

        wait_for(counted, 5, "heartbeats counting the garbage")
        assert st.procs["sim"].poll() is None and st.procs["cpg"].poll() is None  # nobody exits
        assert st.alive("sim") and st.alive("cpg")
        assert dropped["sim"]["joint_targets"] > 50  # the sim's one input
        assert dropped["cpg"]["clock"] > 50 and dropped["cpg"]["cpg_command"] > 50
        assert dropped["cpg"]["lateral_command"] > 50
        since_x0 = round(3.5 / CPG_DT_S)  # 3 s of garbage and 0.5 s after, in sim time

        def walked_on() -> bool:
            body.poll()
            return body.latest.header.sim_tick >= tick0 + since_x0

        wait_for(walked_on, 10, "3.5 s of walking since x0")
        assert body.latest.position[0] - x0 > 0.3  # kept walking through 3 s of garbage
        assert np.isfinite(body.latest.position).all()
        beats.undeclare()
