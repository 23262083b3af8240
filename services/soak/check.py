"""The soak's recording check: did every recorder life keep every message that was sent while it was up?

    lives = read_lives(sorted(folder.glob("cns_*.mcap")))    # killed files are recovered first (record.recover)
    for life in lives:
        life.end_ns = ...; life.pauses = [...]               # from the faults the soak injected
    result = check(lives)                                     # lost, gaps, in flight, downtime

A message is named by its key, ``Header.source_id`` (the publishing Node's start) and ``Header.seq`` (0, 1, ...
per key). What was sent is known from the files themselves: every stream's seq numbers seen in any file, and every
seq number between two seen ones (a publisher numbers without holes), its send time interpolated between theirs
over the publisher's running time (a SIGSTOPped process sends nothing: its stop windows are left out).
Seq numbers below the first one seen of a stream were sent before it, at unknown times: counted as ``unseen_head``,
never as lost.

A recorder life is up from its ready (the send time of its own first heartbeat, which it sends once it subscribes)
to its end (the soak's SIGKILL, restart or final stop), less its SIGSTOP..SIGCONT pauses. A publisher's messages
reach a new subscriber only once the subscription has reached the publisher's session (Zenoh gossips it; on a
loaded machine that took up to 2 s): a life's *route* to a source is the send time of the first heartbeat of that
source (``Header.source_id``) in the life's file — the recorder declares its heartbeat subscription last, and
declarations travel in order, so a source that has it has every other one too. No heartbeat of a source in the file:
its route counts as up ``ROUTE_MAX_S`` after the ready (a source the recorder never hears from still loses its
messages). A message of a stream sent in an up piece ``[a, b]`` is *expected* in that life's file if
``start <= t <= b - IN_FLIGHT_S``, ``start`` being ``a + SETTLE_S`` (after the ready or a SIGCONT), and in the first
piece not before the route of its source (an unseen message's send time is interpolated, and a loaded 200 Hz
publisher jitters by ~10 ms: one estimated just after the route may have gone out before it); sent within
``IN_FLIGHT_S`` before ``b`` it is *in flight* (on the wire, in the recorder's queues), before ``start`` it is
*settling* (no route yet, or after SIGCONT its publisher still drops what its queue held):
both are counted, neither is lost. Times are the senders' ``time.monotonic_ns()``: one host.
"""

from __future__ import annotations

import bisect
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader

from schemas.header_pb2 import Header
from services.recorder.record import TOPIC_METADATA, RecorderError, default_recovered_path, recover

IN_FLIGHT_S = 0.5
"""messages sent this long before a recorder's kill or stop are in flight, not lost [s]"""
SETTLE_S = 0.5
"""messages sent this long after a recorder's ready or SIGCONT are settling, not lost [s]"""
ROUTE_MAX_S = 3.0
"""a source whose heartbeat is not in a life's file counts as routed this long after the life's ready [s]"""
MCAP_MAGIC = b"\x89MCAP0\r\n"
RECORDER = "recorder"

Stream = tuple[str, int]
"""(key, source_id): one publisher's messages on one key"""


def header_of(payload: bytes) -> Header | None:
    """The ``Header`` of a payload, read from its field 1 without decoding the rest (protobuf writes known fields
    in field-number order); None if it has none."""
    if len(payload) < 2 or payload[0] != 0x0A:  # field 1, length-delimited
        return None
    n, shift, i = 0, 0, 1
    while i < len(payload):
        b = payload[i]
        i += 1
        n |= (b & 0x7F) << shift
        if b < 0x80:
            return Header.FromString(payload[i : i + n])
        shift += 7
    return None


@dataclass
class Life:
    """One recorder process: its file and when it was up."""

    path: Path
    """the file it wrote"""
    complete: bool
    """the file has its footer (the recorder finished it); otherwise it was read from a recovered copy"""
    read_from: Path
    """the file read: ``path``, or its ``.recovered.mcap`` copy"""
    streams: dict[Stream, dict[int, int]]
    """seq -> send time [ns] of every message in the file, per stream"""
    ready_ns: int | None
    """send time of the recorder's first heartbeat in its own file [ns]; None: none in it"""
    last_ns: int
    """latest send time in the file [ns]"""
    routes: dict[int, int] = field(default_factory=dict)
    """source_id -> send time of its first heartbeat in the file at or after the ready [ns]: from then on the
    source had the recorder's subscriptions"""
    end_ns: int | None = None
    """when it was killed, restarted or stopped [ns] (the soak says); None: unknown, its last message is used"""
    pauses: list[tuple[int, int]] = field(default_factory=list)
    """SIGSTOP .. SIGCONT intervals [ns]"""

    @property
    def messages(self) -> int:
        return sum(len(s) for s in self.streams.values())

    def up(self) -> list[tuple[int, int]]:
        """The up pieces [ns]: ready .. end, less the pauses."""
        if self.ready_ns is None:
            return []
        end = self.end_ns if self.end_ns is not None else self.last_ns
        pieces, start = [], self.ready_ns
        for a, b in sorted(self.pauses):
            if a > start:
                pieces.append((start, min(a, end)))
            start = max(start, b)
        if end > start:
            pieces.append((start, end))
        return [(a, b) for a, b in pieces if b > a]


def read_life(path: Path) -> Life:
    """Read one recorder file (a killed one through ``recover``); RecorderError if it cannot be opened."""
    complete = path.read_bytes()[-len(MCAP_MAGIC) :] == MCAP_MAGIC
    read_from = path
    if not complete:  # what `cns record --recover` does: the file must open after a SIGKILL
        read_from = default_recovered_path(path)
        recover(path, read_from, overwrite=True)
    streams: dict[Stream, dict[int, int]] = {}
    ready: dict[int, int] = {}  # the recorder's own heartbeat streams: source_id -> send time of its lowest seq
    last_ns = 0
    recorder_key_tail = f"/{RECORDER}/heartbeat"
    try:
        with open(read_from, "rb") as f:
            for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
                if TOPIC_METADATA not in channel.metadata:  # not a bus topic (the Foxglove view's channels)
                    continue
                h = header_of(message.data)
                if h is None or h.source_id == 0:
                    continue
                s = streams.setdefault((channel.topic, h.source_id), {})
                s[h.seq] = h.send_time_ns
                last_ns = max(last_ns, h.send_time_ns)
    except (McapError, ValueError, OSError) as e:
        raise RecorderError(f"{read_from}: cannot be read: {e}") from None
    # its own first beat (seq 0) is in its file: it subscribes before it beats, and a session hears its own puts
    for (k, source), seqs in streams.items():
        if k.endswith(recorder_key_tail) and 0 in seqs:
            ready[source] = seqs[0]
    ready_ns = min(ready.values()) if ready else None
    routes: dict[int, int] = {}
    if ready_ns is not None:
        for (k, source), seqs in streams.items():  # one heartbeat key per source (a Node beats on its own)
            beats = [t for t in seqs.values() if t >= ready_ns] if k.endswith("/heartbeat") else []
            if beats:
                routes[source] = min(beats)
    return Life(path, complete, read_from, streams, ready_ns, last_ns, routes=routes)


def read_lives(paths: Iterable[Path]) -> list[Life]:
    """Every file's life, in the order they were up (by ready time)."""
    lives = [read_life(p) for p in paths]
    return sorted(lives, key=lambda life: (life.ready_ns is None, life.ready_ns or 0))


@dataclass
class CheckResult:
    """What the recordings kept and lost."""

    lost: int = 0
    """messages expected in a life's file and not in it"""
    lost_by_key: dict[str, int] = field(default_factory=dict)
    gaps: int = 0
    """runs of consecutive lost seq numbers"""
    gap_list: list[dict[str, object]] = field(default_factory=list)
    """the first gaps: key, first and last seq, file"""
    in_flight: int = 0
    """messages sent within IN_FLIGHT_S before a kill or stop, not in the file"""
    settling: int = 0
    """messages sent before their source's route in a life, or within SETTLE_S after its ready or a SIGCONT, not in
    the file"""
    unseen_head: int = 0
    """seq numbers below the first seen of a stream (sent before it, at unknown times)"""
    recorded: int = 0
    """messages in the files"""
    expected: int = 0
    """messages expected in some life's file"""
    recorder_downtime_s: float = 0.0
    """from the first ready to the last end, the time no recorder was up [s]"""
    tail_lag_s: float = 0.0
    """largest time from a life's newest message to its end [s]: how far behind the recorder was when it went"""


def service_of(key: str) -> str:
    """The publishing service of a key ``cns/<robot>/<service>/<topic>``."""
    parts = key.split("/")
    return parts[2] if len(parts) > 3 else ""


def _running_time(ta: int, tb: int, frozen: Sequence[tuple[int, int]], fraction: float) -> int:
    """The time ``fraction`` of the way from ``ta`` to ``tb`` counting only the publisher's running time (outside
    its SIGSTOP..SIGCONT windows ``frozen``); plain interpolation when it was frozen the whole time."""
    pieces, start = [], ta
    for a, b in sorted(frozen):
        if b <= start or a >= tb:
            continue
        if a > start:
            pieces.append((start, a))
        start = max(start, b)
    if tb > start:
        pieces.append((start, tb))
    total = sum(b - a for a, b in pieces)
    if total <= 0:
        return ta + int((tb - ta) * fraction)
    left = total * fraction
    for a, b in pieces:
        if left <= b - a:
            return a + int(left)
        left -= b - a
    return tb


def known_messages(
    lives: Sequence[Life], frozen: Mapping[str, Sequence[tuple[int, int]]] | None = None
) -> dict[Stream, tuple[list[int], list[int]]]:
    """Per stream, every seq number known to have been sent (seen, or between two seen) and its send time [ns].
    ``frozen``: service -> its SIGSTOP..SIGCONT windows [ns]; a stopped process sends nothing, so the unseen seq
    numbers between two seen ones are spread over the publisher's running time only."""
    frozen = frozen or {}
    seen: dict[Stream, dict[int, int]] = {}
    for life in lives:
        for stream, in_file in life.streams.items():
            seen.setdefault(stream, {}).update(in_file)
    out: dict[Stream, tuple[list[int], list[int]]] = {}
    for stream, by_seq in seen.items():
        seqs = sorted(by_seq)
        all_seqs: list[int] = []
        times: list[int] = []
        for a, b in zip(seqs, [*seqs[1:], None], strict=True):
            all_seqs.append(a)
            times.append(by_seq[a])
            if b is None or b == a + 1:
                continue
            ta, tb = by_seq[a], by_seq[b]
            windows = frozen.get(service_of(stream[0]), ())
            for s in range(a + 1, b):  # sent between a and b: interpolated send time
                all_seqs.append(s)
                times.append(_running_time(ta, tb, windows, (s - a) / (b - a)))
        out[stream] = (all_seqs, times)
    return out


def check(
    lives: Sequence[Life], max_gaps: int = 20, frozen: Mapping[str, Sequence[tuple[int, int]]] | None = None
) -> CheckResult:
    """Lost, in-flight and settling messages of every life (module docstring); the first ``max_gaps`` gaps.
    ``frozen``: the publishers' SIGSTOP..SIGCONT windows per service (``known_messages``)."""
    r = CheckResult()
    known = known_messages(lives, frozen)
    settle_ns, in_flight_ns = int(SETTLE_S * 1e9), int(IN_FLIGHT_S * 1e9)
    r.recorded = sum(life.messages for life in lives)
    r.unseen_head = sum(seqs[0] for seqs, _ in known.values() if seqs)
    pieces_all: list[tuple[int, int]] = []
    for life in lives:
        pieces = life.up()
        pieces_all += pieces
        if pieces and life.streams:
            newest = max(t for s in life.streams.values() for t in s.values())
            r.tail_lag_s = max(r.tail_lag_s, (pieces[-1][1] - newest) / 1e9)
        for stream, (seqs, times) in known.items():
            have = life.streams.get(stream, {})
            route_ns = life.routes.get(stream[1], (life.ready_ns or 0) + int(ROUTE_MAX_S * 1e9))
            for k, (a, b) in enumerate(pieces):
                start = max(a + settle_ns, route_ns) if k == 0 else a + settle_ns  # after a start or SIGCONT
                lo = bisect.bisect_left(times, a)
                hi = bisect.bisect_right(times, b)
                run: list[int] = []
                for i in range(lo, hi):
                    seq, t = seqs[i], times[i]
                    if seq in have:
                        continue
                    if t < start:
                        r.settling += 1
                    elif t > b - in_flight_ns:
                        r.in_flight += 1
                    else:
                        r.lost += 1
                        r.lost_by_key[stream[0]] = r.lost_by_key.get(stream[0], 0) + 1
                        if run and run[-1] == seq - 1:
                            run.append(seq)
                            continue
                        _gap(r, stream, run, life, max_gaps)
                        run = [seq]
                _gap(r, stream, run, life, max_gaps)
                # expected: in the window, whatever happened
                r.expected += max(0, bisect.bisect_right(times, b - in_flight_ns) - bisect.bisect_left(times, start))
    if pieces_all:
        span = max(b for _, b in pieces_all) - min(a for a, _ in pieces_all)
        r.recorder_downtime_s = round((span - sum(b - a for a, b in pieces_all)) / 1e9, 3)
    r.tail_lag_s = round(r.tail_lag_s, 3)
    return r


def _gap(r: CheckResult, stream: Stream, run: list[int], life: Life, max_gaps: int) -> None:
    if not run:
        return
    r.gaps += 1
    if len(r.gap_list) < max_gaps:
        r.gap_list.append({"key": stream[0], "first_seq": run[0], "last_seq": run[-1], "file": life.path.name})
