"""Which Zenoh queue each output uses (docs/bus.md, Queues): express outputs on ``EXPRESS_PRIORITY``, the batched
ones (heartbeats among them) on the data queue, and an output that switches keeps its stream, on real sessions."""

from __future__ import annotations

import pytest
import zenoh

from schemas.joint_targets_pb2 import JointTargets
from schemas.topics import key
from services.bus.config import EXPRESS_PRIORITY, BusConfig
from services.bus.node import Node
from tests.stack import free_port, wait_for

TIMEOUT_S = 10.0


@pytest.mark.service
def test_express_outputs_have_a_queue_of_their_own_and_heartbeats_are_batched() -> None:
    robot = f"queues{free_port()}"
    with Node("cpg", BusConfig(robot, f"tcp/127.0.0.1:{free_port()}", is_hub=True)) as node:
        express, batched = node.output("joint_targets"), node.output("cpg_state", express=False)
        assert express._pub.priority == EXPRESS_PRIORITY != zenoh.Priority.DATA
        assert batched._pub.priority == zenoh.Priority.DATA
        assert not node._heartbeat.express and node._heartbeat._pub.priority == zenoh.Priority.DATA


@pytest.mark.service
def test_an_output_that_switches_to_batched_keeps_its_stream() -> None:
    robot = f"queues{free_port()}"
    hub = f"tcp/127.0.0.1:{free_port()}"
    with Node("sim", BusConfig(robot, hub, is_hub=True)) as sim, Node("cpg", BusConfig(robot, hub)) as cpg:
        got = sim.session.declare_subscriber(key("joint_targets", robot), zenoh.handlers.FifoChannel(64))
        out = cpg.output("joint_targets")
        wait_for(lambda: out._pub.matching_status.matching, TIMEOUT_S, "the sim's subscription")
        seqs = []
        for t in range(6):
            if t == 3:
                out.set_express(False)  # what the cpg does on a realtime clock
                assert out._pub.priority == zenoh.Priority.DATA
                wait_for(lambda: out._pub.matching_status.matching, TIMEOUT_S, "the new publisher's route")
            out.put(JointTargets(position=[0.1 * t] * 18), t)
            sample = wait_for(got.try_recv, TIMEOUT_S, f"targets of tick {t}")
            m = JointTargets.FromString(sample.payload.to_bytes())
            assert m.header.sim_tick == t
            seqs.append(m.header.seq)
        assert seqs == list(range(6))  # one stream: the seq numbers go on across the switch
        pub = out._pub
        out.set_express(False)  # no change: the same publisher
        assert out._pub is pub and not out.express
