"""The recorder, recovery and replay on real Zenoh sessions (loopback hub on a free port, scouting off).

The test's own ``Node("sim")`` is the hub and publishes; the recorder runs as a subprocess
(``python -m services.recorder``) and is stopped by real signals. Every wait polls a condition.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh
from mcap.reader import make_reader
from mcap.summary import Summary
from mcap.writer import Writer
from mcap_protobuf.decoder import DecoderFactory

from schemas import message_class
from schemas.body_state_pb2 import BodyState
from schemas.clock_pb2 import Clock, ClockMode
from schemas.depth_image_pb2 import DepthImage
from schemas.heartbeat_pb2 import Heartbeat
from schemas.joint_targets_pb2 import JointTargets
from schemas.leg_damage_pb2 import LegDamage
from schemas.proprioception_pb2 import Proprioception
from schemas.topics import key, load_topics
from services.bus.config import BusConfig
from services.bus.node import Node, stamp
from services.recorder import ReplayConfig, Stop, recover, replay
from services.recorder.cli import main as cli_main
from services.recorder.record import McapSink, RecorderConfig, RecorderError, output_path
from services.viz.view import FoxgloveView
from tests.stack import free_port, wait_for

ROBOT = "phage"
TIMEOUT_S = 10.0


@dataclass
class Hub:
    node: Node
    endpoint: str

    @property
    def env(self) -> dict[str, str]:
        return {**os.environ, "CNS_ZENOH_HUB": self.endpoint, "CNS_ROBOT": ROBOT, "CNS_ZENOH_CONNECT": ""}

    @property
    def client_bus(self) -> BusConfig:
        return BusConfig(robot=ROBOT, hub=self.endpoint)


@pytest.fixture
def hub() -> Iterator[Hub]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    node = Node("sim", BusConfig(robot=ROBOT, hub=endpoint, is_hub=True))
    try:
        yield Hub(node, endpoint)
    finally:
        node.close()


class Recorder:
    """``python -m services.recorder`` as a subprocess, and its heartbeat counters."""

    def __init__(self, hub: Hub, out: Path, *args: str) -> None:
        self.out = out
        self._log = out.with_suffix(".log")
        self._err = out.with_suffix(".err")
        self._beats = hub.node.session.declare_subscriber(
            key("heartbeat", ROBOT, service="recorder"), zenoh.handlers.RingChannel(1)
        )
        self.last = Heartbeat()
        with open(self._log, "w") as log, open(self._err, "w") as err:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "services.recorder", str(out), *args], env=hub.env, stdout=log, stderr=err
            )

    def counters(self) -> tuple[dict[str, int], dict[str, int]]:
        """(written, skipped) per topic name, from the newest recorder heartbeat."""
        if (s := self._beats.try_recv()) is not None:
            self.last = Heartbeat.FromString(s.payload.to_bytes())
        return dict(self.last.received), dict(self.last.dropped)

    def wait_written(self, expected: dict[str, int], skipped: dict[str, int] | None = None) -> None:
        def done() -> bool:
            w, d = self.counters()
            return all(w.get(k, 0) >= n for k, n in expected.items()) and all(
                d.get(k, 0) >= n for k, n in (skipped or {}).items()
            )

        wait_for(
            lambda: self.proc.poll() is None and done(),
            TIMEOUT_S,
            f"recorder to write {expected} (has {self.counters()})",
        )

    def stop(self, sig: signal.Signals) -> int:
        self.proc.send_signal(sig)
        return self.proc.wait(timeout=TIMEOUT_S)

    @property
    def stdout(self) -> str:
        return self._log.read_text()

    @property
    def stderr(self) -> str:
        return self._err.read_text()

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=TIMEOUT_S)
        self._beats.undeclare()


@pytest.fixture
def recorders() -> Iterator[list[Recorder]]:
    started: list[Recorder] = []
    try:
        yield started
    finally:
        for r in started:
            r.close()


def publishers(session: zenoh.Session, keys: list[str]) -> dict[str, zenoh.Publisher]:
    """Publishers on ``keys`` (BLOCK: none lost at the sender), returned once every one has a subscriber."""
    pubs = {k: session.declare_publisher(k, congestion_control=zenoh.CongestionControl.BLOCK) for k in keys}
    wait_for(lambda: all(p.matching_status.matching for p in pubs.values()), TIMEOUT_S, f"subscribers on {keys}")
    return pubs


def proprio(i: int) -> Proprioception:
    return stamp(
        Proprioception(
            joint_pos=[0.01 * i] * 18,
            imu_quat=[1.0, 0.0, 0.0, 0.0],
            imu_gyro=[0.0, 0.0, 0.001 * i],
            imu_accel=[0.0, 0.0, 9.81],
            foot_contact=[i % 2 == 0] * 6,
            foot_force=[0.0] * 18,
        ),
        i,
    )


def clock(i: int) -> Clock:
    return stamp(Clock(sim_time_s=0.005 * i, mode=ClockMode.CLOCK_MODE_REALTIME, dt_s=0.005), i)


def decoded(path: Path) -> dict[str, list[tuple[object, object]]]:
    """key -> [(mcap message, decoded protobuf)] in log-time order, read with mcap_protobuf's decoder."""
    out: dict[str, list[tuple[object, object]]] = {}
    with open(path, "rb") as f:
        for _schema, channel, message, proto in make_reader(
            f, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append((message, proto))
    return out


def summary_of(path: Path) -> Summary:
    with open(path, "rb") as f:
        s = make_reader(f).get_summary()
    assert s is not None, f"{path} has no summary"
    return s


# -- recording -------------------------------------------------------------------------------------------
@pytest.mark.service
def test_record_every_topic_sigint(hub: Hub, recorders: list[Recorder], tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    rec = Recorder(hub, out)
    recorders.append(rec)
    keys = [key(t) for t in ("proprioception", "clock", "joint_targets", "leg_damage", "depth")]
    cpg_beat = key("heartbeat", ROBOT, service="cpg")
    pubs = publishers(hub.node.session, [*keys, cpg_beat])

    sent: dict[str, list[bytes]] = {k: [] for k in [*keys, cpg_beat]}

    def put(k: str, msg: object) -> None:
        data = msg.SerializeToString()  # type: ignore[attr-defined]
        pubs[k].put(data)
        sent[k].append(data)

    for i in range(40):
        put(key("proprioception"), proprio(i))
        put(key("clock"), clock(i))
        if i % 2 == 0:
            put(key("joint_targets"), stamp(JointTargets(position=[0.1 * (i % 5)] * 18), i))
    for leg in range(3):
        put(key("leg_damage"), stamp(LegDamage(leg_index=leg, broken=True, fixed_joint_pos=[0.0, 0.5, -1.0]), 40))
    for i in range(2):
        put(key("depth"), stamp(DepthImage(width=4, height=2, encoding="32FC1", step=16, data=bytes(32)), 40 + i))
    for _ in range(2):
        put(cpg_beat, stamp(Heartbeat(service="cpg", state=3, pid=1234, host="test"), 40))
    hub.node.heartbeat(40, force=True)  # cns/phage/sim/heartbeat, through the Node's own publisher
    pubs[key("proprioception")].put(b"\xff\xff\xff\xff")  # not a Proprioception: counted and skipped

    rec.wait_written(
        {"proprioception": 40, "clock": 40, "joint_targets": 20, "leg_damage": 3, "depth": 2, "heartbeat": 3},
        skipped={"proprioception": 1},
    )
    assert rec.stop(signal.SIGINT) == 0, rec.stderr
    assert "Traceback" not in rec.stderr
    assert "cns/phage/sim/proprioception" in rec.stdout and "KiB" in rec.stdout

    summary = summary_of(out)
    table = load_topics()
    schemas = {s.id: s for s in summary.schemas.values()}
    assert all(s.encoding == "protobuf" for s in schemas.values())
    channels = {c.topic: c for c in summary.channels.values() if "cns.topic" in c.metadata}
    concrete = {key(t.name) for t in table if t.pattern == "pub" and not t.placeholders}
    beats = {key("heartbeat", ROBOT, service=s) for s in ("sim", "cpg", "recorder")}
    assert set(channels) == concrete | beats  # one channel per topic, heartbeats one per service
    viz = {c.topic for c in summary.channels.values()} - set(channels)  # Foxglove's types beside ours
    assert {f"cns/{ROBOT}/viz/{v}" for v in ("depth", "joints", "log")} <= viz
    assert all(schemas[c.schema_id].name.startswith("foxglove.") for c in summary.channels.values() if c.topic in viz)
    for c in channels.values():
        t = table[c.metadata["cns.topic"]]
        assert c.message_encoding == "protobuf"
        assert schemas[c.schema_id].name == message_class(t.message).DESCRIPTOR.full_name

    got = decoded(out)
    for k, payloads in sent.items():
        msgs = got[k]
        assert [m.data for m, _ in msgs] == payloads, k  # every message, in order, byte for byte
        assert [m.sequence for m, _ in msgs] == list(range(len(payloads)))
        assert all(m.publish_time == p.header.send_time_ns for m, p in msgs)
        assert all(a.log_time <= b.log_time for (a, _), (b, _) in itertools.pairwise(msgs))
    assert [p.joint_pos[0] for _, p in got[key("proprioception")]] == pytest.approx([0.01 * i for i in range(40)])
    assert [p.header.sim_tick for _, p in got[key("clock")]] == list(range(40))
    assert [p.leg_index for _, p in got[key("leg_damage")]] == [0, 1, 2]
    assert got[key("depth")][0][1].encoding == "32FC1" and len(got[key("depth")][0][1].data) == 32
    assert got[key("heartbeat", ROBOT, service="sim")][0][1].service == "sim"
    assert summary.statistics.message_count == sum(len(v) for v in got.values())


@pytest.mark.service
def test_sigterm_topics_subset_gives_valid_file(hub: Hub, recorders: list[Recorder], tmp_path: Path) -> None:
    out = tmp_path / "clock.mcap"
    rec = Recorder(hub, out, "--topics", "clock")
    recorders.append(rec)
    pubs = publishers(hub.node.session, [key("clock")])
    for i in range(25):
        pubs[key("clock")].put(clock(i).SerializeToString())
    hub.node.heartbeat(force=True)  # not recorded: heartbeat is not in --topics
    rec.wait_written({"clock": 25})
    assert rec.stop(signal.SIGTERM) == 0, rec.stderr
    summary = summary_of(out)
    assert [c.topic for c in summary.channels.values()] == [key("clock")]
    assert summary.statistics.message_count == 25


@pytest.mark.service
def test_duration_stops_by_itself(hub: Hub, recorders: list[Recorder], tmp_path: Path) -> None:
    out = tmp_path / "short.mcap"
    rec = Recorder(hub, out, "--duration", "0.5", "--topics", "clock,heartbeat")
    recorders.append(rec)
    assert rec.proc.wait(timeout=TIMEOUT_S) == 0, rec.stderr
    assert summary_of(out).statistics.message_count >= 1  # at least the recorder's own heartbeat


@pytest.mark.service
def test_sigkill_then_recover(hub: Hub, recorders: list[Recorder], tmp_path: Path) -> None:
    out = tmp_path / "killed.mcap"
    rec = Recorder(hub, out)
    recorders.append(rec)
    pubs = publishers(hub.node.session, [key("proprioception"), key("clock")])
    for i in range(50):
        pubs[key("proprioception")].put(proprio(i).SerializeToString())
        pubs[key("clock")].put(clock(i).SerializeToString())
    rec.wait_written({"proprioception": 50, "clock": 50})

    probe = tmp_path / "probe.mcap"

    def on_disk() -> bool:  # the recorder writes its open chunk out every second
        recover(out, probe, overwrite=True)
        with open(probe, "rb") as f:
            counts = make_reader(f).get_summary().statistics.channel_message_counts
        return sum(counts.values()) >= 100

    wait_for(on_disk, 5.0, "the messages to reach the file")
    assert rec.stop(signal.SIGKILL) == -signal.SIGKILL
    assert not out.read_bytes().endswith(b"\x89MCAP0\r\n")  # no footer: the file is broken

    fixed = tmp_path / "fixed.mcap"
    cmd = [sys.executable, "-m", "services.recorder", "--recover", str(out), "-o", str(fixed)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=30, env=hub.env)
    assert done.returncode == 0, done.stderr
    assert "recovered" in done.stdout
    got = decoded(fixed)
    assert [p.header.sim_tick for _, p in got[key("clock")]] == list(range(50))
    assert [p.joint_pos[0] for _, p in got[key("proprioception")]] == pytest.approx([0.01 * i for i in range(50)])
    assert {s.name for s in summary_of(fixed).schemas.values()} >= {"cns.v1.Clock", "cns.v1.Proprioception"}


@pytest.mark.service
def test_unchunked_writes_every_message_through_and_finishes_its_file(
    hub: Hub, recorders: list[Recorder], tmp_path: Path
) -> None:
    killed = tmp_path / "killed.mcap"
    rec = Recorder(hub, killed, "--unchunked")
    recorders.append(rec)
    pubs = publishers(hub.node.session, [key("clock")])
    for i in range(30):
        pubs[key("clock")].put(clock(i).SerializeToString())
    rec.wait_written({"clock": 30})  # written, so in the OS: a SIGKILL right now loses none of them
    assert rec.stop(signal.SIGKILL) == -signal.SIGKILL
    fixed = tmp_path / "fixed.mcap"
    recover(killed, fixed)
    assert [p.header.sim_tick for _, p in decoded(fixed)[key("clock")]] == list(range(30))

    clean = tmp_path / "clean.mcap"
    rec = Recorder(hub, clean, "--unchunked", "--duration", "1.5")
    recorders.append(rec)
    assert rec.proc.wait(timeout=TIMEOUT_S) == 0, rec.stderr
    assert summary_of(clean).statistics.message_count >= 1  # footer and summary written at the end


@pytest.mark.service
def test_a_recorder_catching_up_writes_every_message_and_thins_only_the_dense_views(
    hub: Hub, recorders: list[Recorder], tmp_path: Path
) -> None:
    """A recorder stopped while the sim publishes finds its FIFOs full on SIGCONT: it writes every bus message,
    and the 200 Hz Foxglove views (transforms, joint states) for the newest samples only (services.recorder.record,
    ``DENSE_VIEWS``), so it is back in step sooner."""
    out = tmp_path / "behind.mcap"
    rec = Recorder(hub, out, "--unchunked")
    recorders.append(rec)
    names = ("body_state", "proprioception", "clock")
    pubs = publishers(hub.node.session, [key(n) for n in names])
    rec.proc.send_signal(signal.SIGSTOP)
    n = 200
    try:
        for i in range(n):
            body = stamp(BodyState(position=[0.001 * i, 0.0, 0.1], orientation=[1.0, 0.0, 0.0, 0.0]), i)
            pubs[key("body_state")].put(body.SerializeToString())
            pubs[key("proprioception")].put(proprio(i).SerializeToString())
            pubs[key("clock")].put(clock(i).SerializeToString())
    finally:
        rec.proc.send_signal(signal.SIGCONT)
    rec.wait_written(dict.fromkeys(names, n))
    assert rec.stop(signal.SIGINT) == 0, rec.stderr
    got = decoded(out)
    for name in names:  # every bus message, in order
        assert [p.header.sim_tick for _, p in got[key(name)]] == list(range(n)), name
    prefix = f"{load_topics().prefix}/{ROBOT}/viz"
    tf, joints = got[f"{prefix}/tf"], got[f"{prefix}/joints"]
    assert 1 <= len(tf) < n and 1 <= len(joints) < n  # thinned while catching up
    newest_tf = {t.child_frame_id: t for t in tf[-1][1].transforms}["torso"]  # the newest pose is in the view
    assert newest_tf.translation.x == pytest.approx(0.001 * (n - 1))


def _write_recording(path: Path, n: int, period_ns: int, chunk_size_bytes: int = 256 * 1024) -> list[bytes]:
    """A recording made with the recorder's own sink (no bus): n proprioception + n clock messages."""
    table = load_topics()
    payloads: list[bytes] = []
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=chunk_size_bytes)
        w.start()
        sink = McapSink(w)
        t0 = time.time_ns()
        for i in range(n):
            for name, msg in (("proprioception", proprio(i)), ("clock", clock(i))):
                data = msg.SerializeToString()
                assert sink.write(key(name), table[name], data, t0 + i * period_ns)
                payloads.append(data)
        w.finish()
    return payloads


@pytest.mark.maths
def test_a_lockstep_block_is_recorded_tick_by_tick(tmp_path: Path) -> None:
    """The sim's one message per lockstep block (``earlier`` rows, issue 17) becomes one recorded message per tick, in
    tick order, none carrying rows, each with the seq the sim gave it; a Foxglove view for each tick."""
    table = load_topics()
    path = tmp_path / "block.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sink = McapSink(w, view=FoxgloveView.for_world({}), robot=ROBOT)
        t0 = time.time_ns()
        for block in range(3):
            last = 12 * block + 11
            rows = [proprio(t) for t in range(12 * block, last)]
            for k, row in enumerate(rows):
                row.header.seq = 12 * block + k
            msg = proprio(last)
            msg.header.seq = last
            msg.earlier.extend(rows)
            assert sink.write(key("proprioception"), table["proprioception"], msg.SerializeToString(), t0 + block)
        w.finish()
    got = decoded(path)
    props = [p for _, p in got[key("proprioception")]]
    assert [p.header.sim_tick for p in props] == list(range(36))
    assert [p.header.seq for p in props] == list(range(36))
    assert not any(len(p.earlier) for p in props)
    assert [round(p.imu_gyro[2], 6) for p in props] == [round(0.001 * i, 6) for i in range(36)]
    assert len(got[f"{table.prefix}/{ROBOT}/viz/joints"]) == 36


@pytest.mark.maths
def test_recover_torn_chunk(tmp_path: Path) -> None:
    whole, torn, fixed = tmp_path / "whole.mcap", tmp_path / "torn.mcap", tmp_path / "fixed.mcap"
    _write_recording(whole, 500, 1_000_000, chunk_size_bytes=8 * 1024)
    data = whole.read_bytes()
    torn.write_bytes(data[: int(len(data) * 0.7)])  # cut inside a chunk, like a kill mid-write
    result = recover(torn, fixed)
    assert not result.complete and 0 < result.messages < 1000
    assert summary_of(fixed).statistics.message_count == result.messages
    assert sum(len(v) for v in decoded(fixed).values()) == result.messages
    assert recover(whole, tmp_path / "again.mcap").complete  # an intact file comes through whole


# -- replay ----------------------------------------------------------------------------------------------
def _listen(session: zenoh.Session) -> tuple[zenoh.Subscriber, list[tuple[str, bytes]]]:
    got: list[tuple[str, bytes]] = []
    keys = {key("proprioception"), key("clock")}

    def on_sample(s: zenoh.Sample) -> None:
        if str(s.key_expr) in keys:
            got.append((str(s.key_expr), s.payload.to_bytes()))

    return session.declare_subscriber(f"cns/{ROBOT}/sim/*", on_sample), got


@pytest.mark.service
def test_replay_republishes_payloads_with_timing(hub: Hub, tmp_path: Path) -> None:
    path = tmp_path / "in.mcap"
    payloads = _write_recording(path, 20, 10_000_000)  # 20 x 10 ms = 0.19 s recorded
    sub, got = _listen(hub.node.session)
    try:
        with pytest.raises(RecorderError, match="live sim"):  # the hub node is a sim
            replay(ReplayConfig(path=path, bus=hub.client_bus, sim_check_s=2.0))
        t0 = time.monotonic()
        summary = replay(ReplayConfig(path=path, rate=0.5, force=True, bus=hub.client_bus))
        wait_for(lambda: len(got) == len(payloads), TIMEOUT_S, "every replayed message")
        assert time.monotonic() - t0 >= 0.19 / 0.5 * 0.9  # the recorded spacing, slowed down by the rate
        assert summary.published == {key("proprioception"): 20, key("clock"): 20}
        assert [d for _, d in got] == payloads  # recorded bytes on recorded keys, in recorded order
    finally:
        sub.undeclare()


@pytest.mark.service
def test_replay_loop_and_topics(hub: Hub, tmp_path: Path) -> None:
    path = tmp_path / "in.mcap"
    _write_recording(path, 10, 1_000_000)
    sub, got = _listen(hub.node.session)
    stop = Stop()
    cfg = ReplayConfig(path=path, rate=4.0, loop=True, topics=("clock",), force=True, bus=hub.client_bus)
    result: list[object] = []
    worker = threading.Thread(target=lambda: result.append(replay(cfg, stop)))
    worker.start()
    try:
        wait_for(lambda: len(got) >= 25, TIMEOUT_S, "three passes of the clock channel")
    finally:
        stop.set()
        worker.join(timeout=TIMEOUT_S)
        sub.undeclare()
    assert {k for k, _ in got} == {key("clock")}
    assert result and result[0].loops >= 3  # type: ignore[attr-defined]


# -- command line ------------------------------------------------------------------------------------------
@pytest.mark.maths
@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["record", "OUT.mcap", "--topics", "nope"], "unknown topic 'nope'"),
        (["record", "OUT.mcap", "--topics", "launcher_control"], "queries are not recorded"),
        (["record"], "OUT.mcap is required"),
        (["record", "EXISTING"], "exists"),
        (["record", "--recover", "NOTMCAP"], "not an MCAP file"),
        (["record", "--recover", "missing.mcap"], "no such file"),
        (["replay", "missing.mcap"], "no such file"),
        (["replay", "NOTMCAP"], "not an MCAP file"),
        (["replay", "TORN", "--force"], "recover"),
        (["replay", "IN", "--topics", "nope"], "unknown topic"),
    ],
)
def test_bad_arguments_give_one_line(
    args: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "EXISTING").write_bytes(b"")
    (tmp_path / "NOTMCAP").write_text("hello\n")
    _write_recording(tmp_path / "IN", 3, 1_000_000)
    (tmp_path / "TORN").write_bytes((tmp_path / "IN").read_bytes()[:-100])
    files = {"OUT.mcap", "EXISTING", "NOTMCAP", "missing.mcap", "IN", "TORN"}  # names of files in tmp_path
    args = [str(tmp_path / a) if a in files else a for a in args]
    assert cli_main(args) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.maths
def test_output_path(tmp_path: Path) -> None:
    bus = BusConfig(robot="r2")
    assert output_path(RecorderConfig(out=tmp_path, bus=bus)).name.startswith("cns_r2_")  # directory: timestamped
    assert output_path(RecorderConfig(out=tmp_path / "new" / "run.mcap", bus=bus)) == tmp_path / "new" / "run.mcap"
    (tmp_path / "run.mcap").write_bytes(b"")
    assert output_path(RecorderConfig(out=tmp_path / "run.mcap", overwrite=True, bus=bus)) == tmp_path / "run.mcap"


@pytest.mark.service
def test_replay_refuses_live_sim_from_the_command_line(hub: Hub, tmp_path: Path) -> None:
    path = tmp_path / "in.mcap"
    _write_recording(path, 3, 1_000_000)
    cmd = [sys.executable, "-m", "services.recorder.cli", "replay", str(path)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=30, env=hub.env)
    assert done.returncode == 2
    assert "live sim" in done.stderr and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


@pytest.mark.service
def test_bench_recorder_writes_cns_up_traffic_in_step_and_catching_up() -> None:
    """``cns bench recorder`` as users run it; speed itself is not asserted (the benchmark measures it)."""
    from services.bench.recorder import TRAFFIC, traffic
    from tests.test_cli import cns

    msgs = traffic(1.0)
    assert {t for t, _, _ in msgs} == set(TRAFFIC) and len(msgs) == 5 * 200 + 17 + 2 + 6 * 10
    out = cns("bench", "recorder", "--json", "--seconds", "1", "--batch", "50")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert r["messages"] == len(msgs) and r["batch"] == 50
    for mode in ("in_step", "catching_up", "no_view"):
        assert r[f"{mode}_msg_per_s"] > 0
        assert r[f"{mode}_rtf"] == pytest.approx(r[f"{mode}_msg_per_s"] / r["stack_msg_per_s"], rel=2e-2)
    bad = cns("bench", "recorder", "--batch", "0")
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1, bad.stderr
