"""The recorder service: every topic of the table, from the bus into MCAP (design brief §6).

    cfg = RecorderConfig(out=Path("run.mcap"), duration_s=10.0)
    with stop_on_signals() as stop:
        summary = record(cfg, stop)       # returns on SIGINT/SIGTERM or after the duration
    recover(Path("killed.mcap"))          # a file without footer (SIGKILL) -> killed.recovered.mcap

File layout: zstd-compressed chunks of at most ``chunk_size_bytes`` (uncompressed), and the open chunk
is written out every ``flush_period_s`` as well, so a SIGKILL loses at most about that much (``unchunked``: no
chunks, every message reaches the OS as it is written, so a SIGKILL loses only what is in flight). One schema
per message type (``protobuf`` encoding, ``FileDescriptorSet`` data), one channel per Zenoh key (channel
topic = the full key, e.g. ``cns/phage/sim/proprioception``; heartbeats have one channel per service).
Each message: ``log_time`` = receive time [ns since the Unix epoch], ``publish_time`` =
``header.send_time_ns`` (the sender's monotonic clock) when it decodes and is set, else ``log_time``;
``sequence`` counts the messages of the channel from 0. Payloads that do not decode as the topic's
message type are counted and skipped. Metadata: ``cns`` (robot, host, start time, topics) and ``cns.world`` (the
``WORLD_ENV`` variables that are set: the course the sim plays, for ``cns render``).
"""

from __future__ import annotations

import io
import os
import re
import struct
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, Protocol

import zenoh
from google.protobuf.message import DecodeError, Message
from mcap.exceptions import InvalidMagic, McapError
from mcap.records import Attachment, Channel, Chunk, DataEnd, Footer, Metadata, Schema
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from schemas import file_descriptor_set, message_class
from schemas.heartbeat_pb2 import ServiceState
from schemas.topics import Topic, TopicTable, load_topics, subscription_key
from schemas.topics import key as topic_key
from services import __version__
from services.bus.config import BusConfig
from services.bus.lifecycle import Stop, stop_on_signals
from services.bus.node import Node
from services.bus.validate import EARLIER
from services.constants import WORLD_ENV, WORLD_METADATA
from services.viz.view import FoxgloveMessage, FoxgloveView, viz_key

SERVICE = "recorder"
PROTOBUF = "protobuf"  # MCAP schema and message encoding
LIBRARY = f"cns-recorder {__version__}"
CHUNK_SIZE_BYTES = 256 * 1024
FLUSH_PERIOD_S = 1.0
TOPIC_METADATA = "cns.topic"  # channel metadata: the topic name of schemas/topics.yaml
FIFO_CAPACITY = 1 << 16
_DRAIN_BATCH = 1000  # messages per topic and loop pass before the timers are served
DENSE_VIEWS = frozenset({"body_state", "proprioception"})
"""topics whose Foxglove view (the 200 Hz transforms and joint states) a recorder that is behind makes for the newest
sample of a pass only: every bus message is still written, and catching up after a stall takes about a third of the
time (``cns bench recorder``)"""
BEHIND = 4
"""samples taken from one FIFO in one pass above which the recorder counts as catching up"""
_IDLE_S = 0.001  # sleep when every FIFO is empty: bounds the error of the receive time stamp


class RecorderError(ValueError):
    """A user-facing error (bad topic name, unreadable file): one line, exit code 2."""


# -- the topic table ---------------------------------------------------------------------------------
def recordable_topics(names: Sequence[str] = (), table: TopicTable | None = None) -> tuple[Topic, ...]:
    """The published (non-query) topics of the table, or the named subset, in table order."""
    table = load_topics() if table is None else table
    if not names:
        return tuple(t for t in table if t.pattern == "pub")
    wanted = set()
    for n in names:
        try:
            t = table[n]
        except KeyError:
            raise RecorderError(f"unknown topic {n!r}; known: {', '.join(table.names)}") from None
        if t.pattern != "pub":
            raise RecorderError(f"topic {n!r} is a query ({t.key}); queries are not recorded")
        wanted.add(n)
    return tuple(t for t in table if t.name in wanted)


def topic_of_key(key_expr: str, table: TopicTable | None = None) -> Topic | None:
    """The table topic a concrete key belongs to (any robot), or None."""
    table = load_topics() if table is None else table
    for t in table:
        pattern = re.escape(t.key)
        for p in t.placeholders:
            pattern = pattern.replace(re.escape("{" + p + "}"), "[^/]+")
        if re.fullmatch(f"{re.escape(table.prefix)}/[^/]+/{pattern}", key_expr):
            return t
    return None


# -- writing -----------------------------------------------------------------------------------------
@dataclass
class ChannelStats:
    """One MCAP channel of a recording."""

    key: str
    topic: str
    channel_id: int
    messages: int = 0
    bytes: int = 0


class McapSink:
    """Writes bus payloads into an MCAP ``Writer``: schemas and channels on first use, checked payloads; with a
    ``view``, beside each payload the Foxglove messages it gives (``cns/<robot>/viz/...``, services.viz)."""

    def __init__(self, writer: Writer, view: FoxgloveView | None = None, robot: str = "") -> None:
        self.writer = writer
        self.view, self.robot, self.prefix = view, robot, load_topics().prefix
        self.channels: dict[str, ChannelStats] = {}
        self.viz_channels: dict[str, ChannelStats] = {}  # the view's, apart: counters and summaries are the bus's
        self.skipped: dict[str, int] = {}  # key -> payloads that did not decode
        self.last_error = ""
        self.last_sim_tick = 0
        self._schemas: dict[str, int] = {}

    def schema_id(self, message: str) -> int:
        if message not in self._schemas:
            cls = message_class(message)
            self._schemas[message] = self.writer.register_schema(
                name=cls.DESCRIPTOR.full_name, encoding=PROTOBUF, data=file_descriptor_set(cls)
            )
        return self._schemas[message]

    def channel(self, key_expr: str, t: Topic) -> ChannelStats:
        """The channel of a key (registered on first use)."""
        ch = self.channels.get(key_expr)
        if ch is None:
            cid = self.writer.register_channel(
                topic=key_expr,
                message_encoding=PROTOBUF,
                schema_id=self.schema_id(t.message),
                metadata={TOPIC_METADATA: t.name},
            )
            ch = self.channels[key_expr] = ChannelStats(key_expr, t.name, cid)
        return ch

    def write(self, key_expr: str, t: Topic, payload: bytes, log_time_ns: int, view: bool = True) -> bool:
        """Check that the payload decodes as the topic's message and write it; False if skipped. ``view``: also the
        Foxglove messages it gives (with a view)."""
        msg: Message = message_class(t.message)()
        try:
            msg.ParseFromString(payload)
        except (DecodeError, ValueError) as e:
            self.skipped[key_expr] = self.skipped.get(key_expr, 0) + 1
            self.last_error = f"{key_expr}: cannot decode as {t.message}: {e}"
            return False
        if EARLIER in msg.DESCRIPTOR.fields_by_name and (rows := getattr(msg, EARLIER)):
            # a lockstep block (the sim's proprioception, body state): each earlier tick a message of its own, then
            # the newest without them, so a recording has every tick however the bus carried it
            for row in rows:
                self._add(key_expr, t, row, row.SerializeToString(), log_time_ns, view)
            msg.ClearField(EARLIER)
            payload = msg.SerializeToString()
        self._add(key_expr, t, msg, payload, log_time_ns, view)
        return True

    def _add(self, key_expr: str, t: Topic, msg: Message, payload: bytes, log_time_ns: int, view: bool) -> None:
        publish_time_ns = log_time_ns
        if msg.DESCRIPTOR.fields_by_name.get("header") is not None and msg.HasField("header"):
            publish_time_ns = msg.header.send_time_ns or log_time_ns
            if t.name == "clock" or msg.header.sim_tick > self.last_sim_tick:
                self.last_sim_tick = msg.header.sim_tick
        ch = self.channel(key_expr, t)
        self.writer.add_message(
            channel_id=ch.channel_id,
            log_time=log_time_ns,
            data=payload,
            publish_time=publish_time_ns,
            sequence=ch.messages,
        )
        ch.messages += 1
        ch.bytes += len(payload)
        if view:
            self._view(key_expr, t, msg, log_time_ns)

    def write_view(self, key_expr: str, t: Topic, payload: bytes, log_time_ns: int) -> None:
        """The Foxglove messages of a payload already written with ``view=False`` (a thinned batch's newest)."""
        msg: Message = message_class(t.message)()
        msg.ParseFromString(payload)  # it decoded when written
        self._view(key_expr, t, msg, log_time_ns)

    def _view(self, key_expr: str, t: Topic, msg: Message, log_time_ns: int) -> None:
        if self.view is not None:
            service = key_expr.split("/")[-2] if t.name == "heartbeat" else ""
            for viz_topic, viz_msg in self.view.on_message(t.name, msg, log_time_ns, service):
                self.write_viz(viz_topic, viz_msg, log_time_ns)

    def write_viz(self, topic: str, msg: FoxgloveMessage, log_time_ns: int) -> None:
        """A Foxglove message on ``cns/<robot>/<topic>``, its well-known schema registered on first use."""
        key = viz_key(self.prefix, self.robot, topic)
        ch = self.viz_channels.get(key)
        if ch is None:
            schema = msg.get_schema()
            if schema.name not in self._schemas:
                self._schemas[schema.name] = self.writer.register_schema(
                    name=schema.name, encoding=schema.encoding, data=bytes(schema.data)
                )
            cid = self.writer.register_channel(
                topic=key, message_encoding=PROTOBUF, schema_id=self._schemas[schema.name], metadata={}
            )
            ch = self.viz_channels[key] = ChannelStats(key, topic, cid)
        data = msg.encode()
        self.writer.add_message(
            channel_id=ch.channel_id, log_time=log_time_ns, data=data, publish_time=log_time_ns, sequence=ch.messages
        )
        ch.messages += 1
        ch.bytes += len(data)


def write_batch(sink: McapSink, t: Topic, batch: Sequence[tuple[str, bytes]]) -> None:
    """One topic's (key, payload) samples taken from its FIFO in one pass, in order, each stamped with the time it
    is written. Behind (more than ``BEHIND`` of them), a ``DENSE_VIEWS`` topic's Foxglove view is made for the
    newest one that decodes only."""
    thin = t.name in DENSE_VIEWS and len(batch) > BEHIND
    newest: tuple[str, bytes, int] | None = None
    for key_expr, payload in batch:
        t_ns = time.time_ns()
        if sink.write(key_expr, t, payload, t_ns, view=not thin) and thin:
            newest = (key_expr, payload, t_ns)
    if newest is not None:
        sink.write_view(newest[0], t, newest[1], newest[2])


# -- the service ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RecorderConfig:
    """What to record and where."""

    out: Path
    """output file (missing parent directories are made), or an existing directory for a
    ``cns_<robot>_<YYYYmmdd-HHMMSS>.mcap`` file"""
    duration_s: float | None = None
    """stop after this many seconds (None: on SIGINT/SIGTERM only)"""
    topics: tuple[str, ...] = ()
    """topic names of schemas/topics.yaml (empty: every published topic)"""
    overwrite: bool = False
    """replace an existing output file"""
    chunk_size_bytes: int = CHUNK_SIZE_BYTES
    """uncompressed size at which a chunk is written"""
    flush_period_s: float = FLUSH_PERIOD_S
    """the open chunk is written at least this often (bounds the loss on SIGKILL)"""
    fifo_capacity: int = FIFO_CAPACITY
    """samples each topic's FIFO holds before Zenoh's thread waits for the recorder"""
    foxglove: bool = True
    """write Foxglove's well-known messages beside ours (3D scene and transforms, depth as RawImage, joint states,
    service logs: services.viz), for the world the sim plays (``WORLD_ENV``)"""
    unchunked: bool = False
    """every message goes to the OS as it is written (no chunks, no compression, an unbuffered file): a SIGKILL
    loses only what was in flight, not the last ``flush_period_s``; the file is larger"""
    bus: BusConfig = field(default_factory=BusConfig.from_env)


@dataclass(frozen=True)
class RecordSummary:
    """What a recording holds."""

    path: Path
    size_bytes: int
    duration_s: float
    channels: tuple[ChannelStats, ...]
    skipped: dict[str, int]
    stopped_by: str
    viz_channels: tuple[ChannelStats, ...] = ()
    """the Foxglove channels written beside the bus's (services.viz)"""

    @property
    def messages(self) -> int:
        return sum(c.messages for c in self.channels)

    def format(self) -> str:
        """Messages per key (keys with messages or skipped payloads), then totals and file size."""
        by_key = {c.key: c for c in self.channels}
        keys = sorted({c.key for c in self.channels if c.messages} | set(self.skipped))
        width = max((len(k) for k in keys), default=3)
        lines = [f"{'key':<{width}}  {'messages':>8}  {'skipped':>7}  {'bytes':>10}"]
        for k in keys:
            c = by_key.get(k)
            n, b = (c.messages, c.bytes) if c else (0, 0)
            lines.append(f"{k:<{width}}  {n:>8}  {self.skipped.get(k, 0):>7}  {b:>10}")
        silent = sorted(c.topic for c in self.channels if not c.messages)
        if silent:
            lines.append(f"no messages on: {', '.join(silent)}")
        if self.viz_channels:
            n_viz = sum(c.messages for c in self.viz_channels)
            lines.append(f"foxglove: {n_viz} messages on {', '.join(c.topic for c in self.viz_channels)}")
        lines.append(
            f"{self.messages} messages on {len(keys)} keys in {self.duration_s:.1f} s -> {self.path} "
            f"({self.size_bytes / 1024:.1f} KiB)"
        )
        return "\n".join(lines)


def _sink_counters(sink: McapSink) -> tuple[dict[str, int], dict[str, int]]:
    """Messages written / skipped per topic name, for the recorder's heartbeat."""
    received: dict[str, int] = {}
    for c in sink.channels.values():
        received[c.topic] = received.get(c.topic, 0) + c.messages
    dropped: dict[str, int] = {}
    for k, n in sink.skipped.items():
        topic = topic_of_key(k)
        name = topic.name if topic else k
        dropped[name] = dropped.get(name, 0) + n
    return received, dropped


def output_path(cfg: RecorderConfig) -> Path:
    """The file to write: ``cfg.out``, or a timestamped file when it is a directory (``-2``, ``-3``, ... appended
    when a recorder of the same second has it, e.g. one restarted at once); checked."""
    out = cfg.out
    if out.is_dir():
        stem = time.strftime(f"cns_{cfg.bus.robot}_%Y%m%d-%H%M%S")
        out = out / f"{stem}.mcap"
        n = 1
        while out.exists():
            n += 1
            out = out.with_name(f"{stem}-{n}.mcap")
    if out.parent.exists() and not out.parent.is_dir():
        raise RecorderError(f"{out.parent} is not a directory")
    if out.exists() and not cfg.overwrite:
        raise RecorderError(f"{out} exists (--overwrite replaces it)")
    return out


def record(
    cfg: RecorderConfig, stop: Stop | None = None, on_ready: Callable[[Path], None] | None = None
) -> RecordSummary:
    """Record until ``stop`` is set or ``cfg.duration_s`` has passed; the file is always finished."""
    stop = Stop() if stop is None else stop
    topics = recordable_topics(cfg.topics)
    path = output_path(cfg)
    robot = cfg.bus.robot
    t_start_s = time.monotonic()
    t_end_s = t_start_s + cfg.duration_s if cfg.duration_s is not None else float("inf")

    sink: McapSink | None = None
    with Node(SERVICE, cfg.bus) as node:  # before the file: a bad bus setting leaves no empty file behind
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "wb") as f:
            writer = (
                # a 1-byte buffer writes every record through at once (mcap wraps a raw file in a buffer of its own)
                Writer(io.BufferedWriter(f.raw, buffer_size=1), use_chunking=False, compression=CompressionType.NONE)
                if cfg.unchunked
                else Writer(f, chunk_size=cfg.chunk_size_bytes, compression=CompressionType.ZSTD)
            )
            view = FoxgloveView.for_world(os.environ) if cfg.foxglove else None
            sink = McapSink(writer, view, robot)
            node.extra_counters = lambda: _sink_counters(sink)

            subscribers: list[zenoh.Subscriber] = []
            handlers: list[zenoh.Handler[zenoh.Sample] | None] = []
            # heartbeats last: declarations travel in order, so a publisher whose heartbeat reaches us has every
            # other subscription of ours too (the soak's route test, services/soak/check.py)
            declared = sorted(topics, key=lambda t: t.name == "heartbeat")

            def drain() -> int:
                """Write what the FIFOs hold (at most a batch per topic, ``write_batch``)."""
                n = 0
                for i, h in enumerate(handlers):
                    batch: list[zenoh.Sample] = []
                    while h is not None and len(batch) < _DRAIN_BATCH:
                        try:
                            sample = h.try_recv()
                        except zenoh.ZError:  # undeclared and empty
                            handlers[i] = None
                            break
                        if sample is None:
                            break
                        batch.append(sample)
                    puts = [(str(s.key_expr), s.payload.to_bytes()) for s in batch if s.kind == zenoh.SampleKind.PUT]
                    write_batch(sink, declared[i], puts)
                    n += len(batch)
                return n

            try:
                writer.start(profile="", library=LIBRARY)
                writer.add_metadata(
                    "cns",
                    {
                        "robot": robot,
                        "host": node.host,
                        "start_time_ns": str(time.time_ns()),
                        "topics": ",".join(t.name for t in topics),
                    },
                )
                writer.add_metadata(WORLD_METADATA, {k: os.environ[k] for k in WORLD_ENV if os.environ.get(k)})
                for t in topics:  # concrete topics get their channel now, per-service ones when first seen
                    if not t.placeholders:
                        sink.channel(topic_key(t.name, robot), t)
                writer.flush()
                for t in declared:
                    sub = node.session.declare_subscriber(
                        subscription_key(t, robot), zenoh.handlers.FifoChannel(cfg.fifo_capacity)
                    )
                    subscribers.append(sub)
                    handlers.append(sub.handler)
                node.set_state(ServiceState.SERVICE_STATE_RUNNING)
                node.heartbeat(force=True)
                if on_ready is not None:
                    on_ready(path)
                next_flush_s = time.monotonic() + cfg.flush_period_s
                while not stop and time.monotonic() < t_end_s:
                    if not drain():
                        time.sleep(_IDLE_S)
                    if time.monotonic() >= next_flush_s:
                        writer.flush()  # the open chunk goes to the OS: a SIGKILL loses at most this period
                        next_flush_s = time.monotonic() + cfg.flush_period_s
                    node.heartbeat(sink.last_sim_tick)
                node.set_state(ServiceState.SERVICE_STATE_STOPPING)
                node.heartbeat(sink.last_sim_tick, force=True)
            finally:  # whatever happened: keep what was received and finish the file (summary, footer)
                for sub in subscribers:
                    sub.undeclare()
                while drain():
                    pass
                writer.finish()
    return RecordSummary(
        path=path,
        size_bytes=path.stat().st_size,
        duration_s=time.monotonic() - t_start_s,
        channels=tuple(sink.channels.values()) if sink else (),
        skipped=dict(sink.skipped) if sink else {},
        stopped_by=stop.signal_name or ("duration" if cfg.duration_s is not None else ""),
        viz_channels=tuple(sink.viz_channels.values()) if sink else (),
    )


def main(cfg: RecorderConfig, stop: Stop | None = None) -> int:
    """Run the recorder service until SIGINT/SIGTERM, ``stop`` or the duration; print the summary. Exit code."""

    def ready(path: Path) -> None:
        what = f"{len(recordable_topics(cfg.topics))} topics of robot {cfg.bus.robot}"
        until = f"for {cfg.duration_s:g} s" if cfg.duration_s is not None else "until Ctrl-C"
        print(f"recording {what} to {path} {until}", file=sys.stderr, flush=True)

    return run_until_stopped("record", lambda s: record(cfg, s, on_ready=ready), stop)


class _Formats(Protocol):
    def format(self) -> str: ...


def run_until_stopped(command: str, work: Callable[[Stop], _Formats], stop: Stop | None = None) -> int:
    """``work`` under a ``Stop`` set by SIGINT/SIGTERM, then its summary on stdout: exit code 0; a RecorderError
    or a bus that cannot be opened is one line ``cns <command>: error: ...`` on stderr, exit code 2."""
    try:
        with stop_on_signals(stop) as stop_event:
            summary = work(stop_event)
    except RecorderError as e:
        print(f"cns {command}: error: {e}", file=sys.stderr)
        return 2
    except zenoh.ZError as e:
        print(f"cns {command}: error: cannot open the Zenoh session: {e}", file=sys.stderr)
        return 2
    print(summary.format(), flush=True)
    return 0


# -- recovery ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RecoverResult:
    """What ``recover`` could read back."""

    path_in: Path
    path_out: Path
    messages: int
    channels: int
    complete: bool
    """the input's data section was whole (reading reached its end record)"""
    stopped_by: str
    """why reading stopped early ("" at the footer)"""

    def format(self) -> str:
        how = "data section complete" if self.complete else f"read up to: {self.stopped_by}"
        return f"recovered {self.messages} messages on {self.channels} channels -> {self.path_out} ({how})"


def default_recovered_path(path_in: Path) -> Path:
    return path_in.with_name(f"{path_in.stem}.recovered.mcap")


def _records(f: BinaryIO) -> Iterator[object]:
    """Every record up to the data end, chunks opened and CRC-checked; stops at the first damaged one."""
    for rec in StreamReader(f, emit_chunks=True, validate_crcs=False, record_size_limit=2**31).records:
        if isinstance(rec, Chunk):
            yield from breakup_chunk(rec, validate_crc=True)  # a torn last chunk fails here
        else:
            yield rec
        if isinstance(rec, DataEnd | Footer):
            return


def recover(path_in: Path, path_out: Path | None = None, overwrite: bool = False) -> RecoverResult:
    """Copy every complete chunk of a (possibly truncated) MCAP file into a new, valid file."""
    path_in = Path(path_in)
    path_out = default_recovered_path(path_in) if path_out is None else Path(path_out)
    if not path_in.is_file():
        raise RecorderError(f"{path_in}: no such file")
    if path_out.resolve() == path_in.resolve():
        raise RecorderError("the recovered file must differ from the input")
    if path_out.exists() and not overwrite:
        raise RecorderError(f"{path_out} exists (--overwrite replaces it)")
    schemas: dict[int, int] = {}  # input id -> output id
    channels: dict[int, int] = {}
    messages = 0
    complete = False
    stopped_by = ""
    with open(path_in, "rb") as fin:
        try:
            records = _records(fin)
            first = next(records, None)
        except (InvalidMagic, McapError, ValueError, EOFError, struct.error) as e:
            raise RecorderError(f"{path_in}: not an MCAP file ({type(e).__name__})") from None
        with open(path_out, "wb") as fout:
            w = Writer(fout, chunk_size=CHUNK_SIZE_BYTES, compression=CompressionType.ZSTD)
            library = getattr(first, "library", "") or LIBRARY
            w.start(profile=getattr(first, "profile", ""), library=f"{library} (recovered)")
            try:
                for rec in records:
                    if isinstance(rec, Schema) and rec.id not in schemas:
                        schemas[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
                    elif isinstance(rec, Channel) and rec.id not in channels:
                        if rec.schema_id != 0 and rec.schema_id not in schemas:
                            continue  # its schema was lost: its messages cannot be read
                        channels[rec.id] = w.register_channel(
                            rec.topic, rec.message_encoding, schemas.get(rec.schema_id, 0), dict(rec.metadata)
                        )
                    elif isinstance(rec, McapMessage) and rec.channel_id in channels:
                        w.add_message(channels[rec.channel_id], rec.log_time, rec.data, rec.publish_time, rec.sequence)
                        messages += 1
                    elif isinstance(rec, Metadata):
                        w.add_metadata(rec.name, dict(rec.metadata))
                    elif isinstance(rec, Attachment):
                        w.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type, rec.data)
                    elif isinstance(rec, DataEnd | Footer):
                        complete = True
            except Exception as e:  # any damage ends the readable part
                stopped_by = f"{type(e).__name__} {e}".strip() or type(e).__name__
            w.finish()
    return RecoverResult(path_in, path_out, messages, len(channels), complete, "" if complete else stopped_by)
