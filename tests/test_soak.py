"""The soak's pieces on real Zenoh sessions: the publishers' sequence numbers (``Header.seq``, ``source_id``) and
the recording check on the files of a recorder that was SIGKILLed and started again (``cns soak``, docs/soak.md)."""

from __future__ import annotations

from pathlib import Path

import pytest
import zenoh

from schemas.clock_pb2 import Clock, ClockMode
from schemas.heartbeat_pb2 import Heartbeat
from schemas.topics import key
from services.bus.config import BusConfig
from services.bus.node import Node
from services.recorder.record import RecorderConfig, output_path
from tests.stack import free_port, wait_for

TIMEOUT_S = 10.0


def _clock(tick: int) -> Clock:
    return Clock(sim_time_s=0.005 * tick, mode=ClockMode.CLOCK_MODE_LOCKSTEP, dt_s=0.005)


@pytest.mark.service
def test_every_put_stamps_seq_and_the_nodes_source_id() -> None:
    robot = f"soak{free_port()}"
    hub = f"tcp/127.0.0.1:{free_port()}"
    with Node("sim", BusConfig(robot, hub, is_hub=True)) as node, Node("probe", BusConfig(robot, hub)) as other:
        sub = node.session.declare_subscriber(key("clock", robot), zenoh.handlers.FifoChannel(64))
        beats = node.session.declare_subscriber(key("heartbeat", robot, service="sim"), zenoh.handlers.FifoChannel(8))
        out = node.output("clock")
        for tick in range(3):
            out.put(_clock(tick), tick)
        assert out.repeat(2, period_s=0.0)  # a lockstep re-send is a put of its own
        node.heartbeat(force=True)
        got = [Clock.FromString(s.payload.to_bytes()) for s in iter(sub.try_recv, None)]
        assert [(m.header.sim_tick, m.header.seq) for m in got] == [(0, 0), (1, 1), (2, 2), (2, 3)]
        assert {m.header.source_id for m in got} == {node.source_id} and node.source_id != 0
        assert got[3].header.send_time_ns > got[2].header.send_time_ns  # the re-send says when it went out
        hb = Heartbeat.FromString(wait_for(beats.try_recv, TIMEOUT_S, "the heartbeat").payload.to_bytes())
        assert (hb.header.seq, hb.header.source_id) == (0, node.source_id)  # its own key: its own count
        assert other.source_id != node.source_id  # every Node (every start of a service) is a new stream


@pytest.mark.maths
def test_two_recorder_lives_in_one_second_get_two_files(tmp_path: Path) -> None:
    bus = BusConfig(robot="r2")
    first = output_path(RecorderConfig(out=tmp_path, bus=bus))
    first.write_bytes(b"")
    second = output_path(RecorderConfig(out=tmp_path, bus=bus))
    if second.stem.startswith(first.stem):  # the same second (a new second gives a plain new name)
        assert second.name == f"{first.stem}-2.mcap"
    second.write_bytes(b"")
    assert output_path(RecorderConfig(out=tmp_path, bus=bus)) not in (first, second)
