"""The fast path of a hop (issue 17 item 1, design brief §3): a reply the loop prepared, handed to Zenoh by the
answering Node's callback, on real Zenoh sessions."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import zenoh

from schemas.joint_targets_pb2 import JointTargets
from schemas.topics import key
from services.bus.config import BusConfig
from services.bus.node import Node
from tests.messages import lockstep_clock
from tests.stack import free_port, wait_for

TIMEOUT_S = 10.0


@pytest.mark.service
def test_a_prepared_reply_goes_out_from_the_callback_once_with_the_header_of_the_moment() -> None:
    robot = f"fast{free_port()}"
    hub = f"tcp/127.0.0.1:{free_port()}"
    with Node("sim", BusConfig(robot, hub, is_hub=True)) as sim, Node("cpg", BusConfig(robot, hub)) as cpg:
        clock = sim.output("clock")
        targets = sim.session.declare_subscriber(key("joint_targets", robot), zenoh.handlers.FifoChannel(64))
        out = cpg.output("joint_targets")
        cpg.answer_ready("clock", out)  # no loop runs on the cpg side: only its Zenoh callback answers
        rows = {t: np.linspace(-1.0, 1.0, 18) * t / 10 for t in range(1, 4)}
        for t, q in rows.items():
            out.prepare(JointTargets(position=q.tolist()), t)
        assert out.is_ready(2) and not out.is_ready(4)

        wait_for(lambda: clock._pub.matching_status.matching, TIMEOUT_S, "the cpg's subscription to the clock")
        got: list[JointTargets] = []
        for t in (1, 2, 2, 3, 4):  # tick 2 asked twice: its reply goes out once; tick 4 has none prepared
            clock.put(lockstep_clock(t), t)
            if t in (1, 2, 3) and t not in [m.header.sim_tick for m in got]:
                sample = wait_for(targets.try_recv, TIMEOUT_S, f"the reply to tick {t}")
                got.append(JointTargets.FromString(sample.payload.to_bytes()))
        time.sleep(0.3)
        assert targets.try_recv() is None  # nothing more: not for the repeated tick 2, nor for tick 4
        assert [m.header.sim_tick for m in got] == [1, 2, 3]
        for m in got:
            np.testing.assert_allclose(m.position, rows[m.header.sim_tick])
            assert m.header.source_id == cpg.source_id and m.header.send_time_ns > 0
        assert [m.header.seq for m in got] == [0, 1, 2]
        assert out.fast == 3 and not out.put_ready(2)  # sent once: the loop's fallback finds nothing to send


@pytest.mark.maths
def test_only_one_of_two_racing_senders_sends_a_prepared_reply() -> None:
    robot = f"fast{free_port()}"
    with Node("cpg", BusConfig(robot, f"tcp/127.0.0.1:{free_port()}", is_hub=True)) as node:
        out = node.output("joint_targets")
        sent = []
        for t in range(200):
            out.prepare(JointTargets(position=[0.0] * 18), t)
            a = threading.Thread(target=lambda t=t: sent.append(out.put_ready(t)))
            a.start()
            sent.append(out.put_ready(t))
            a.join()
        assert sum(sent) == 200 and out.fast == 200
