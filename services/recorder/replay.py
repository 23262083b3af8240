"""Replay: a recording back on the bus, payloads on their recorded keys with the recorded timing.

    with stop_on_signals() as stop:
        summary = replay(ReplayConfig(path=Path("run.mcap"), rate=2.0), stop)

Messages go out in ``log_time`` order, spaced by their recorded receive times divided by ``rate``.
The payloads are the recorded bytes, unchanged (their headers keep the recorded sim ticks and send
times). Replaying while a live sim runs would mix two bodies on the same keys, so ``replay`` refuses
when a ``sim`` liveliness token of a recorded robot is present, unless ``force``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import zenoh
from mcap.reader import make_reader
from mcap.writer import MCAP0_MAGIC

from schemas.heartbeat_pb2 import ServiceState
from schemas.topics import Topic, liveliness_key, load_topics
from schemas.topics import key as topic_key
from services.bus.config import BusConfig
from services.bus.node import Node
from services.constants import WORLD_ENV, WORLD_METADATA
from services.recorder.record import TOPIC_METADATA, RecorderError, Stop, run_until_stopped, topic_of_key
from services.viz.live import LiveServer
from services.viz.view import FoxgloveView

SERVICE = "replay"
_SLICE_S = 0.02  # longest sleep between checks of the stop flag and heartbeats


@dataclass(frozen=True)
class ReplayConfig:
    """What to replay and how."""

    path: Path
    """the MCAP file (a killed recorder's file: ``cns record --recover`` it first)"""
    rate: float = 1.0
    """speed factor: 2.0 plays twice as fast"""
    loop: bool = False
    """start again at the end, until stopped"""
    topics: tuple[str, ...] = ()
    """topic names of schemas/topics.yaml (empty: every recorded channel)"""
    force: bool = False
    """replay even while a live sim is on the bus"""
    wait_subscribers_s: float = 1.0
    """before the first message, wait up to this long for every key to have a subscriber"""
    sim_check_s: float = 1.0
    """how long to look for a sim liveliness token"""
    foxglove_port: int | None = None
    """also serve the replayed messages live to Foxglove on this WebSocket port (services.viz), in the recorded world"""
    bus: BusConfig = field(default_factory=BusConfig.from_env)


@dataclass(frozen=True)
class ReplaySummary:
    """What was published."""

    path: Path
    published: dict[str, int]
    loops: int
    duration_s: float
    stopped_by: str

    def format(self) -> str:
        width = max((len(k) for k in self.published), default=3)
        lines = [f"{'key':<{width}}  {'published':>9}"]
        lines += [f"{k:<{width}}  {n:>9}" for k, n in sorted(self.published.items())]
        lines.append(
            f"{sum(self.published.values())} messages ({self.loops} pass{'es' * (self.loops != 1)}) "
            f"in {self.duration_s:.1f} s from {self.path}"
        )
        return "\n".join(lines)


def live_services(session: zenoh.Session, service: str, robots: set[str], timeout_s: float) -> list[str]:
    """Liveliness keys of ``service`` present on the bus for any of ``robots``."""
    found: list[str] = []
    for robot in sorted(robots):
        for reply in session.liveliness().get(liveliness_key(service, robot), timeout=timeout_s):
            if reply.ok is not None:
                found.append(str(reply.ok.key_expr))
    return found


def _select_channels(path: Path, topics: tuple[str, ...], own_heartbeat: str) -> dict[int, str]:
    """Channel id -> key of the channels to replay; RecorderError on a bad file or topic name."""
    table = load_topics()
    for n in topics:
        if n not in table.names:
            raise RecorderError(f"unknown topic {n!r}; known: {', '.join(table.names)}")
    if not path.is_file():
        raise RecorderError(f"{path}: no such file")
    with open(path, "rb") as f:
        if f.read(len(MCAP0_MAGIC)) != MCAP0_MAGIC:
            raise RecorderError(f"{path}: not an MCAP file")
        f.seek(0)
        try:
            summary = make_reader(f).get_summary()
        except Exception:  # a torn footer or summary: mcap raises whatever it meets
            summary = None
    if summary is None:
        raise RecorderError(f"{path}: no summary (a killed recording? `cns record --recover` it first)")
    out: dict[int, str] = {}
    counts = summary.statistics.channel_message_counts if summary.statistics else None
    for cid, ch in summary.channels.items():
        if counts is not None and not counts.get(cid):
            continue  # silent channel: nothing to publish
        name = ch.metadata.get(TOPIC_METADATA)
        if name is None:
            t = topic_of_key(ch.topic, table)
            name = t.name if t else None
        if ch.topic == own_heartbeat:
            continue  # a replay recorded earlier: that key is this node's own
        if name is None:
            continue  # not a bus topic (the Foxglove views the recorder writes beside them)
        if not topics or name in topics:
            out[cid] = ch.topic
    return out


def replay(cfg: ReplayConfig, stop: Stop | None = None, on_ready: Callable[[], None] | None = None) -> ReplaySummary:
    """Publish the recording (once, or until ``stop`` with ``cfg.loop``); returns the counts."""
    if not cfg.rate > 0:
        raise RecorderError(f"rate must be > 0, got {cfg.rate}")
    stop = Stop() if stop is None else stop
    channels = _select_channels(cfg.path, cfg.topics, topic_key("heartbeat", cfg.bus.robot, service=SERVICE))
    if not channels:
        which = f" of topics {','.join(cfg.topics)}" if cfg.topics else ""
        raise RecorderError(f"{cfg.path}: no channel{which} to replay")
    robots = {k.split("/")[1] for k in channels.values() if k.count("/") >= 2}
    published: dict[str, int] = dict.fromkeys(channels.values(), 0)
    t_start_s = time.monotonic()
    loops = 0
    with Node(SERVICE, cfg.bus) as node:
        if not cfg.force:
            sims = live_services(node.session, "sim", robots, cfg.sim_check_s)
            if sims:
                raise RecorderError(f"a live sim is on the bus ({', '.join(sims)}); stop it or use --force")
        # BLOCK: a replay is a data source, not a control loop; under load it slows down rather than drops
        block = zenoh.CongestionControl.BLOCK
        pubs = {k: node.session.declare_publisher(k, congestion_control=block) for k in published}
        try:
            deadline_s = time.monotonic() + cfg.wait_subscribers_s
            while (
                time.monotonic() < deadline_s
                and not stop
                and not all(p.matching_status.matching for p in pubs.values())  # type: ignore[attr-defined]
            ):
                time.sleep(_SLICE_S)
            node.set_state(ServiceState.SERVICE_STATE_RUNNING)
            node.heartbeat(force=True)
            live = _live_server(cfg, channels)
            if on_ready is not None:
                on_ready()
            try:
                while not stop:
                    loops += 1
                    if not _play_once(cfg, node, pubs, channels, published, stop, live) or not cfg.loop:
                        break  # an empty pass ends a loop too
            finally:
                if live is not None:
                    live[0].stop()
            node.set_state(ServiceState.SERVICE_STATE_STOPPING)
            node.heartbeat(force=True)
        finally:
            for p in pubs.values():
                p.undeclare()
    return ReplaySummary(cfg.path, published, loops, time.monotonic() - t_start_s, stop.signal_name)


def _live_server(cfg: ReplayConfig, channels: dict[int, str]) -> tuple[LiveServer, dict[str, Topic]] | None:
    """With ``cfg.foxglove_port``: a Foxglove server in the recording's world and the topic of every replayed key."""
    if cfg.foxglove_port is None:
        return None
    world: dict[str, str] = {}
    with open(cfg.path, "rb") as f:
        for m in make_reader(f).iter_metadata():
            if m.name == WORLD_METADATA:
                world = {k: v for k, v in m.metadata.items() if k in WORLD_ENV}
    table = load_topics()
    topics = {k: t for k in channels.values() if (t := topic_of_key(k, table)) is not None}
    robot = next(iter(channels.values())).split("/")[1]
    server = LiveServer(cfg.foxglove_port, robot, FoxgloveView.for_world(world))
    print(f"foxglove: serving the replay at {server.clients_url} (Foxglove: Open connection)", file=sys.stderr)
    return server, topics


def _play_once(
    cfg: ReplayConfig,
    node: Node,
    pubs: dict[str, zenoh.Publisher],
    channels: dict[int, str],
    published: dict[str, int],
    stop: Stop,
    live: tuple[LiveServer, dict[str, Topic]] | None = None,
) -> int:
    """One pass over the file with the recorded spacing; returns the messages published."""
    n = 0
    t0_log_ns: int | None = None
    t0_s = time.monotonic()
    with open(cfg.path, "rb") as f:
        reader = make_reader(f)
        for _schema, channel, message in reader.iter_messages(
            topics=sorted(set(channels.values())), log_time_order=True
        ):
            if channel.id not in channels:
                continue
            if t0_log_ns is None:
                t0_log_ns = message.log_time
            due_s = t0_s + (message.log_time - t0_log_ns) / 1e9 / cfg.rate
            while (wait_s := due_s - time.monotonic()) > 0 and not stop:
                time.sleep(min(wait_s, _SLICE_S))
                node.heartbeat()
            if stop:
                break
            pubs[channel.topic].put(message.data)
            if live is not None:
                live[0].log(live[1][channel.topic], channel.topic, message.data, time.time_ns())
            published[channel.topic] += 1
            n += 1
            node.heartbeat()
    return n


def main(cfg: ReplayConfig, stop: Stop | None = None) -> int:
    """Replay until the end (never with ``loop``), ``stop`` or SIGINT/SIGTERM; print the summary. Exit code."""

    def ready() -> None:
        print(f"replaying {cfg.path}", file=sys.stderr, flush=True)

    return run_until_stopped("replay", lambda s: replay(cfg, s, on_ready=ready), stop)
