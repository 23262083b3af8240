"""The soak's pieces on real Zenoh sessions: the publishers' sequence numbers (``Header.seq``, ``source_id``) and
the recording check on the files of a recorder that was SIGKILLed and started again (``cns soak``, docs/soak.md)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh

from schemas.clock_pb2 import Clock
from schemas.heartbeat_pb2 import Heartbeat, ServiceState
from schemas.topics import key
from services.bus.config import BusConfig
from services.bus.node import Node, now_ns
from services.recorder.record import RecorderConfig, output_path
from services.soak.check import Life, check, read_lives
from tests.messages import home_proprioception, lockstep_clock
from tests.stack import ROOT, free_port, wait_for

TIMEOUT_S = 10.0


@pytest.mark.service
def test_every_put_stamps_seq_and_the_nodes_source_id() -> None:
    robot = f"soak{free_port()}"
    hub = f"tcp/127.0.0.1:{free_port()}"
    with Node("sim", BusConfig(robot, hub, is_hub=True)) as node, Node("probe", BusConfig(robot, hub)) as other:
        sub = node.session.declare_subscriber(key("clock", robot), zenoh.handlers.FifoChannel(64))
        beats = node.session.declare_subscriber(key("heartbeat", robot, service="sim"), zenoh.handlers.FifoChannel(8))
        out = node.output("clock")
        for tick in range(3):
            out.put(lockstep_clock(tick), tick)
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


class _Publisher:
    """The test's sim: Clock and Proprioception at about 200 Hz and its heartbeat at 10 Hz from a thread, through
    ``Output.put``."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.outs = [node.output("clock"), node.output("proprioception")]
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        tick, prop = 0, home_proprioception(0)
        while not self._done.wait(0.005):
            self.outs[0].put(lockstep_clock(tick), tick)
            self.outs[1].put(prop, tick)
            self.node.heartbeat(tick)
            tick += 1

    def close(self) -> None:
        self._done.set()
        self._thread.join()


def _recorder(env: dict[str, str], folder: Path, beats: zenoh.Subscriber) -> subprocess.Popen[bytes]:
    """``python -m services.recorder --unchunked FOLDER``, returned once its heartbeat says RUNNING."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "services.recorder", "--unchunked", str(folder)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )

    def running() -> bool:
        assert proc.poll() is None, "the recorder exited"
        return any(
            (hb := Heartbeat.FromString(s.payload.to_bytes())).pid == proc.pid
            and hb.state == ServiceState.SERVICE_STATE_RUNNING
            for s in iter(beats.try_recv, None)
        )

    wait_for(running, 30.0, "the recorder to run")
    return proc


@pytest.mark.service
def test_recording_check_on_a_recorder_killed_and_started_again(tmp_path: Path) -> None:
    robot, hub = f"soak{free_port()}", f"tcp/127.0.0.1:{free_port()}"
    env = {**os.environ, "CNS_ZENOH_HUB": hub, "CNS_ROBOT": robot, "CNS_ZENOH_CONNECT": "", "PYTHONPATH": str(ROOT)}
    with Node("sim", BusConfig(robot, hub, is_hub=True)) as node:
        beats = node.session.declare_subscriber(
            key("heartbeat", robot, service="recorder"), zenoh.handlers.FifoChannel(256)
        )
        pub = _Publisher(node)
        try:
            first = _recorder(env, tmp_path, beats)
            time.sleep(1.5)
            killed_ns = now_ns()
            first.send_signal(signal.SIGKILL)
            assert first.wait(TIMEOUT_S) == -signal.SIGKILL
            time.sleep(0.5)  # downtime: what is sent now is in no file
            second = _recorder(env, tmp_path, beats)
            time.sleep(1.5)
            stopped_ns = now_ns()
            second.send_signal(signal.SIGINT)
            assert second.wait(TIMEOUT_S) == 0
        finally:
            pub.close()

    paths = sorted(tmp_path.glob("cns_*.mcap"))
    assert len(paths) == 2
    lives = read_lives(paths)
    assert not lives[0].complete and lives[0].read_from.name.endswith(".recovered.mcap")  # read through recover
    lives[0].end_ns, lives[1].end_ns = killed_ns, stopped_ns
    sim = next(s for s in lives[1].streams if s[0] == key("clock", robot))[1]
    assert lives[1].ready_ns is not None and lives[1].ready_ns <= lives[1].routes[sim]  # the sim's beat came
    result = check(lives)
    assert result.lost == 0 and result.gaps == 0, result.gap_list
    assert result.expected > 100  # two topics at up to 200 Hz (fewer on a busy machine), 0.5 s of each life
    assert 0.5 <= result.recorder_downtime_s < 10.0

    clock_key = key("clock", robot)
    stream = next(s for s in lives[1].streams if s[0] == clock_key)
    seqs = sorted(lives[1].streams[stream])
    middle = seqs[len(seqs) // 2 : len(seqs) // 2 + 5]
    for seq in middle:  # a hole in the middle of a life: five lost messages, one gap
        del lives[1].streams[stream][seq]
    result = check(lives)
    assert (result.lost, result.gaps, result.lost_by_key) == (5, 1, {clock_key: 5})
    assert result.gap_list[0]["first_seq"] == middle[0] and result.gap_list[0]["last_seq"] == middle[-1]


@pytest.mark.maths
def test_a_life_expects_a_sources_messages_from_its_first_heartbeat_on() -> None:
    ready, s = 10**9, 10**8  # the recorder's ready [ns]; 0.1 s
    mid = ("cns/r/mid/cpg_command", 7)

    def life(beat_ns: int | None) -> Life:
        streams = {("cns/r/recorder/heartbeat", 1): {0: ready}, mid: {0: ready, 9: ready + 9 * s}}
        if beat_ns is not None:
            streams[("cns/r/mid/heartbeat", 7)] = {0: beat_ns}
        lf = Life(Path("x.mcap"), True, Path("x.mcap"), streams, ready, ready + 9 * s)
        lf.routes = {7: beat_ns} if beat_ns is not None else {}
        lf.end_ns = ready + 50 * s
        return lf

    # seq 1..8 were sent (0.1 .. 0.8 s after the ready) and are not in the file: before mid's first heartbeat in
    # the file (0.45 s) and within the 0.5 s after the ready settling, after both lost
    r = check([life(ready + 45 * s // 10)])
    assert (r.settling, r.lost, r.gap_list[0]["first_seq"], r.gap_list[0]["last_seq"]) == (4, 4, 5, 8)
    assert check([life(None)]).lost == 0  # no beat: routed ROUTE_MAX_S (3 s) after the ready, all settling
    # a beat at once: expected from the end of the settling window (0.5 s after the ready) on, as after a SIGCONT
    assert check([life(ready)]).lost == 4


@pytest.mark.maths
def test_messages_a_stopped_publisher_had_not_sent_are_placed_after_its_sigcont() -> None:
    ready, s = 10**9, 10**8  # the recorder's ready [ns]; 0.1 s
    mid = ("cns/r/mid/cpg_command", 7)
    # mid sent seq 0..9 every 0.1 s, was SIGSTOPped at 0.9 s until 2.9 s, and its seq 10..19 went out after SIGCONT,
    # while this recorder had been killed at 2.0 s; seq 20 is in a later recorder's file (at 3.1 s)
    first = {i: ready + i * s for i in range(10)}
    lf = Life(Path("a.mcap"), True, Path("a.mcap"), {("cns/r/recorder/heartbeat", 1): {0: ready}, mid: first},
              ready, ready + 9 * s, routes={7: ready})  # fmt: skip
    lf.end_ns = ready + 20 * s
    later = Life(Path("b.mcap"), True, Path("b.mcap"), {("cns/r/recorder/heartbeat", 2): {0: ready + 30 * s},
                 mid: {20: ready + 31 * s}}, ready + 30 * s, ready + 31 * s, routes={7: ready + 30 * s})  # fmt: skip
    stop = (ready + 9 * s + 10**6, ready + 29 * s)  # 1 ms after seq 9 .. 2.9 s
    # spread evenly over 0.9 .. 3.1 s (0.2 s apart), seq 10..12 fall in the first life's up time before its
    # in-flight window: lost
    assert check([lf, later]).lost == 3
    # a stopped process sends nothing: they went out after 2.9 s, when no recorder was up
    assert check([lf, later], frozen={"mid": [stop]}).lost == 0
    assert check([lf, later], frozen={"high": [stop]}).lost == 3  # another service's stop changes nothing
