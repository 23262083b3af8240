"""A service's presence on the bus: one Zenoh session, typed outputs and validated latest-value
inputs, a liveliness token and a heartbeat (design brief §3–4).

    with Node("cpg") as node:
        targets = node.output("joint_targets")      # topic names of schemas/topics.yaml
        prop = node.input("proprioception")
        while running:
            msg = prop.poll()          # newest valid message since the last poll, or None
            ...
            node.heartbeat(sim_tick)   # from the main loop, so a hung loop stops beating

Inputs keep the latest value: Zenoh's thread puts samples in a small Rust-side ring, the loop takes
the newest (``poll``) or blocks on it (``wait``, woken straight from Rust); decoding and validation
happen in the caller's loop. A message that does not decode or fails the input's ``validate.Checker``
(the generic rules and the receiver's own ``Rules``, ``node.input(topic, rules=...)``) is dropped,
counted (``Heartbeat.dropped``) and logged with its key.
"""

from __future__ import annotations

import itertools
import logging
import os
import secrets
import socket
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Generic, TypeVar

import zenoh
from google.protobuf.message import DecodeError, Message

from schemas import message_class
from schemas.clock_pb2 import ClockMode
from schemas.header_pb2 import Header
from schemas.heartbeat_pb2 import Heartbeat, ServiceState
from schemas.topics import key as topic_key
from schemas.topics import liveliness_key, load_topics
from services.bus.config import EXPRESS_PRIORITY, BusConfig
from services.bus.validate import EARLIER, Checker, Rules

M = TypeVar("M", bound=Message)
log = logging.getLogger("cns.bus")

HEARTBEAT_PERIOD_S = 0.1  # 10 Hz
MAX_READY_TICKS = 120  # prepared replies older than this many ticks behind the newest are forgotten
REPEAT_PERIOD_S = 0.1  # lockstep: an answer the sim still waits for goes out again this often (as the sim's tick)
#: A peer whose heartbeat is older than this is lost (3 missed beats): hangs are seen within 0.5 s.
HEARTBEAT_TIMEOUT_S = 0.3
#: Lockstep: a level being waited for is hung only after this long without a heartbeat. The sim stands at its
#: tick meanwhile, so a late beat costs nothing but time, while giving up on a level that is merely slow (a busy
#: machine starves a process for tenths of a second) makes another robot; a dead process still drops its
#: liveliness token within milliseconds (issue 17, item 3).
LOCKSTEP_HEARTBEAT_TIMEOUT_S = 3.0


def now_ns() -> int:
    return time.monotonic_ns()


def stamp(msg: M, sim_tick: int) -> M:
    """Fill the common header's sim tick and monotonic send time and return the message (``Output.put`` adds the
    publisher's ``seq`` and ``source_id``)."""
    msg.header.sim_tick = int(sim_tick)
    msg.header.send_time_ns = now_ns()
    return msg


def new_source_id() -> int:
    """A random 64-bit publisher id (``Header.source_id``), never 0 (0 marks an unstamped message)."""
    return secrets.randbits(64) or 1


class Output(Generic[M]):
    """A typed publisher on ``cns/<robot>/<service>/<topic>``.

    Every put stamps ``header.seq`` (0, 1, 2, ... per output, repeats included) and ``header.source_id`` (the
    Node's, or one of its own): a receiver or a recording can tell which messages of a publisher it missed."""

    def __init__(
        self,
        session: zenoh.Session,
        key_expr: str,
        cls: type[M],
        express: bool = True,
        source_id: int | None = None,
    ) -> None:
        self.key = key_expr
        self.cls = cls
        self._session = session
        self.express = express
        self._pub = self._declare(express)
        self.source_id = new_source_id() if source_id is None else source_id
        self._seq = itertools.count()  # header.seq of the next put; next() is atomic, and a callback puts too
        self.sent = 0
        self.repeated = 0  # puts by ``repeat``, not in ``sent``
        self.fast = 0  # prepared replies put by ``put_ready`` (from a callback or the loop)
        self._last: tuple[int | None, bytes, float] | None = None  # (tick, payload, monotonic time of the put)
        self._ready: dict[int, bytes] = {}  # tick -> body of the reply prepared for it (header: sim_tick only)

    def _declare(self, express: bool) -> zenoh.Publisher:
        # express: sent at once, not batched (the control messages on a tick budget), on a queue of their own
        # (``EXPRESS_PRIORITY``); the others may batch, so a stalled link holds many of them per queued batch
        return self._session.declare_publisher(
            self.key,
            congestion_control=zenoh.CongestionControl.DROP,
            express=express,
            priority=EXPRESS_PRIORITY if express else zenoh.Priority.DATA,
        )

    def set_express(self, express: bool) -> None:
        """From now on send express or batched (a level that learns the clock's mode: express where the sim waits on
        the answer, lockstep; batched in realtime). Call it from the loop that puts, not beside ``put_ready``."""
        if express != self.express:
            old, self._pub, self.express = self._pub, self._declare(express), express
            old.undeclare()

    def put(self, msg: M, sim_tick: int | None = None) -> None:
        if not isinstance(msg, self.cls):
            raise TypeError(f"{self.key} carries {self.cls.__name__}, got {type(msg).__name__}")
        if sim_tick is not None:
            stamp(msg, sim_tick)
        self._last = (sim_tick, self._put(msg), time.monotonic())
        self.sent += 1

    def put_block(self, msg: M, earlier: Sequence[M], sim_tick: int) -> None:
        """Lockstep with blocks: ``msg`` of tick ``sim_tick`` carrying the block's earlier ticks' messages as its
        ``earlier`` rows (Proprioception, BodyState), in one put. Each row keeps the sim tick and send time it was
        ``stamp``-ed with when its tick was stepped, and takes the next ``seq`` and the source id, as if it had gone
        out alone: the recorder's per-tick messages read as an unbroken stream."""
        rows = getattr(msg, EARLIER)  # AttributeError for a message without rows: a caller's mistake
        for row in earlier:
            row.header.seq = next(self._seq)
            row.header.source_id = self.source_id
        rows.extend(earlier)
        self.put(msg, sim_tick)

    def _put(self, msg: M) -> bytes:
        header = msg.header  # every message of the table has one (field 1)
        header.seq = next(self._seq)
        header.source_id = self.source_id
        payload = msg.SerializeToString()
        self._pub.put(payload)
        return payload

    # -- the fast path (design brief §3): a reply prepared by the loop, handed to Zenoh from a callback ----------
    def prepare(self, msg: M, sim_tick: int) -> None:
        """Keep ``msg`` as the reply to tick ``sim_tick``, serialised now; ``put_ready(sim_tick)`` sends it with the
        send time, seq and source id of the moment it goes out. Replies of ticks before it are forgotten."""
        if not isinstance(msg, self.cls):
            raise TypeError(f"{self.key} carries {self.cls.__name__}, got {type(msg).__name__}")
        msg.header.Clear()
        msg.header.sim_tick = int(sim_tick)
        body = msg.SerializeToString()
        for t in list(self._ready):  # a copy: the callback thread pops meanwhile
            if t < sim_tick - MAX_READY_TICKS:
                self._ready.pop(t, None)
        self._ready[int(sim_tick)] = body

    def put_ready(self, sim_tick: int) -> bool:
        """Send the reply prepared for ``sim_tick``, once: whoever asks first (the callback or the loop's fallback)
        sends it, the other gets False. No computing beyond the 30-byte header: safe from a Zenoh callback."""
        body = self._ready.pop(int(sim_tick), None)  # dict.pop is atomic: one sender per prepared reply
        if body is None:
            return False
        # a second header field merges into the first (protobuf): the body's tick, plus time, seq and source
        header = Header(
            sim_tick=int(sim_tick), send_time_ns=now_ns(), seq=next(self._seq), source_id=self.source_id
        ).SerializeToString()
        payload = body + b"\x0a" + bytes([len(header)]) + header  # field 1, length-delimited; a header < 128 bytes
        self._pub.put(payload)
        self._last = (int(sim_tick), payload, time.monotonic())
        self.fast += 1
        return True

    def is_ready(self, sim_tick: int) -> bool:
        """Whether a reply to ``sim_tick`` is prepared and not sent yet."""
        return int(sim_tick) in self._ready

    def repeat(self, sim_tick: int, period_s: float = REPEAT_PERIOD_S) -> bool:
        """Lockstep: put the last message again if it is stamped ``sim_tick`` and went out over ``period_s`` ago;
        whether it did. A put can be lost (a peer whose subscription has not reached this session yet, a full
        queue under DROP congestion) while the sim stands at its tick until the answer arrives; the receivers
        take the message stamped with their tick, so a copy is harmless there. Not for realtime: a LateralCommand
        applies δm_p once per message. The copy is a put of its own: a new ``seq`` and the send time of now."""
        if self._last is None or self._last[0] != sim_tick or time.monotonic() - self._last[2] < period_s:
            return False
        msg = self.cls.FromString(self._last[1])  # the payload, not the caller's object, which it may reuse
        msg.header.send_time_ns = now_ns()
        self._last = (sim_tick, self._put(msg), time.monotonic())
        self.repeated += 1
        return True

    def close(self) -> None:
        self._pub.undeclare()


WAKE_ATTACHMENT = b"cns-wake"  # marks the session-local samples that end an ``Input.wait`` timeout
WAKE_PERIOD_S = 0.01  # how often a waiting input is woken to check its deadline


class _Waker:
    """Ends ``Input.wait`` timeouts without a Python callback on Zenoh's thread.

    A blocking ``recv`` on a Zenoh ring wakes the main thread straight from Rust, the fastest way a
    Python loop can learn of a sample (no GIL hand-over to a callback thread). It has no timeout, so
    one daemon thread per node puts an empty, marked, session-local sample on the key of every input
    that is waiting, every ``WAKE_PERIOD_S``; the input then checks its deadline.
    """

    def __init__(self, session: zenoh.Session) -> None:
        self._session = session
        self._lock = threading.Lock()
        self._waiting: dict[str, zenoh.Publisher] = {}
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._run, name="cns-waker", daemon=True)
        self._thread.start()

    def arm(self, key_expr: str) -> None:
        with self._lock:
            pub = self._publishers.get(key_expr)
            if pub is None:
                pub = self._session.declare_publisher(key_expr, allowed_destination=zenoh.Locality.SESSION_LOCAL)
                self._publishers[key_expr] = pub
            self._waiting[key_expr] = pub

    def disarm(self, key_expr: str) -> None:
        with self._lock:
            self._waiting.pop(key_expr, None)

    def _run(self) -> None:
        while not self._closed.wait(WAKE_PERIOD_S):
            with self._lock:
                pubs = list(self._waiting.values())
            for pub in pubs:
                try:
                    pub.put(b"", attachment=WAKE_ATTACHMENT)
                except zenoh.ZError:  # closing
                    return

    def close(self) -> None:
        self._closed.set()
        self._thread.join(timeout=1.0)
        with self._lock:
            for pub in self._publishers.values():
                pub.undeclare()
            self._publishers.clear()
            self._waiting.clear()


def _is_wake(sample: zenoh.Sample) -> bool:
    a = sample.attachment
    return a is not None and a.to_bytes() == WAKE_ATTACHMENT


class Input(Generic[M]):
    """A latest-value input with validation and drop counting.

    Zenoh's thread puts samples into a small Rust-side ring; ``poll`` takes the newest, ``wait``
    blocks on it (woken straight from Rust). Decoding and validation run in the caller's thread.
    """

    RING = 8  # room for the newest value next to a few wake samples (and garbage); the newest valid sample wins

    def __init__(
        self,
        session: zenoh.Session,
        key_expr: str,
        cls: type[M],
        name: str,
        waker: _Waker,
        rules: Rules | None = None,
    ) -> None:
        self.key = key_expr
        self.cls = cls
        self.name = name
        self._check = Checker(cls.DESCRIPTOR, rules)
        # a lockstep block's earlier ticks (Proprioception, BodyState rows) are the recorder's, which reads the raw
        # payloads: a service reads the newest tick, so its input drops the rows unread (and unchecked)
        self._rows = EARLIER in cls.DESCRIPTOR.fields_by_name
        self._waker = waker
        self._sub = session.declare_subscriber(key_expr, zenoh.handlers.RingChannel(self.RING))
        self.received = 0
        self.dropped = 0
        self.last_error = ""
        self.latest: M | None = None
        self.latest_time_s = -float("inf")  # monotonic time of the newest valid message
        self._last_log_s = -float("inf")
        self._logged = 0

    def _pending(self, first: zenoh.Sample | None) -> list[zenoh.Sample]:
        """The non-wake samples among ``first`` and what the ring holds now, oldest first."""
        out = [] if first is None or _is_wake(first) else [first]
        while (s := self._sub.try_recv()) is not None:
            if not _is_wake(s):
                out.append(s)
        return out

    def _newest_valid(self, samples: list[zenoh.Sample]) -> M | None:
        """The newest valid message of ``samples``, tried newest first: each invalid one on the way is dropped and
        counted, the older ones are superseded. So garbage sent after a valid message does not hide it."""
        for sample in reversed(samples):
            if (msg := self._accept(sample)) is not None:
                return msg
        return None

    def poll(self) -> M | None:
        """The newest valid message that arrived since the last poll, or None."""
        return self._newest_valid(self._pending(None))

    def poll_all(self) -> list[M]:
        """Every valid message waiting in the ring, oldest first (for on-demand commands, where the
        one before the newest matters too)."""
        out = []
        while (s := self._sub.try_recv()) is not None:
            if not _is_wake(s) and (msg := self._accept(s)) is not None:
                out.append(msg)
        return out

    def wait(self, timeout_s: float) -> M | None:
        """Block up to ``timeout_s`` (to within ``WAKE_PERIOD_S``) for a valid message, then as ``poll``."""
        msg = self._newest_valid(self._pending(None))
        if msg is None and timeout_s > 0.0:
            deadline = time.monotonic() + timeout_s
            self._waker.arm(self.key)
            try:
                while msg is None and time.monotonic() < deadline:
                    msg = self._newest_valid(self._pending(self._sub.recv()))
            finally:
                self._waker.disarm(self.key)
        return msg

    def _accept(self, sample: zenoh.Sample | None) -> M | None:
        if sample is None:
            return None
        msg = self.cls()
        try:
            msg.ParseFromString(sample.payload.to_bytes())
            if self._rows:
                msg.ClearField(EARLIER)
            reason = self._check(msg)
        except (DecodeError, ValueError, TypeError) as e:  # garbage bytes, wrong types
            reason = f"cannot decode as {self.cls.__name__}: {e}"
        if reason is not None:
            self.dropped += 1
            self.last_error = f"{sample.key_expr}: {reason}"
            now_s = time.monotonic()
            if now_s - self._last_log_s >= 1.0:  # at most one line a second per input
                log.warning("dropped %d message(s) on %s; last: %s", self.dropped - self._logged, self.name, reason)
                self._last_log_s, self._logged = now_s, self.dropped
            return None
        self.received += 1
        self.latest = msg
        self.latest_time_s = time.monotonic()
        return msg

    def age_s(self) -> float:
        """Seconds since the newest valid message (inf before the first)."""
        return time.monotonic() - self.latest_time_s

    def close(self) -> None:
        self._sub.undeclare()


@dataclass
class PeerStatus:
    alive_token: bool = False
    last_beat_s: float = -float("inf")  # monotonic time the last heartbeat arrived
    state: int = ServiceState.SERVICE_STATE_UNSPECIFIED
    beats: int = 0
    pid: int = 0  # of the last heartbeat: tells a restarted process from a leftover one
    host: str = ""


@dataclass
class PeerWatch:
    """Which services are up: liveliness token present *and* a heartbeat within the timeout.

    Liveliness catches a dead process in milliseconds; the heartbeat catches a hung one (SIGSTOP),
    whose token lingers for the lease (~10 s).
    """

    session: zenoh.Session
    robot: str
    timeout_s: float = HEARTBEAT_TIMEOUT_S
    peers: dict[str, PeerStatus] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._live = self.session.liveliness().declare_subscriber(
            liveliness_key("*", self.robot), zenoh.handlers.FifoChannel(256), history=True
        )
        # a ring, not a FIFO: a full FIFO blocks Zenoh's callback thread, which stalls every subscription of the
        # process (seen: a test probe that did not poll for 20 s stopped receiving anything); old beats may go
        self._beats = self.session.declare_subscriber(
            topic_key("heartbeat", self.robot, service="*"), zenoh.handlers.RingChannel(1024)
        )

    def poll(self) -> None:
        while (s := self._live.try_recv()) is not None:
            name = str(s.key_expr).rsplit("/", 1)[-1]
            self.peers.setdefault(name, PeerStatus()).alive_token = s.kind == zenoh.SampleKind.PUT
        while (s := self._beats.try_recv()) is not None:
            hb = Heartbeat()
            try:
                hb.ParseFromString(s.payload.to_bytes())
            except DecodeError:
                continue
            name = str(s.key_expr).split("/")[2]
            p = self.peers.setdefault(name, PeerStatus())
            p.last_beat_s, p.state, p.beats, p.pid, p.host = time.monotonic(), hb.state, p.beats + 1, hb.pid, hb.host

    def alive(self, name: str, lockstep: bool = False) -> bool:
        """Up and not hung (a heartbeat within ``timeout_s``; in lockstep within ``LOCKSTEP_HEARTBEAT_TIMEOUT_S``);
        call ``poll`` first."""
        p = self.peers.get(name)
        timeout_s = max(self.timeout_s, LOCKSTEP_HEARTBEAT_TIMEOUT_S) if lockstep else self.timeout_s
        return p is not None and p.alive_token and time.monotonic() - p.last_beat_s < timeout_s

    def close(self) -> None:
        self._live.undeclare()
        self._beats.undeclare()


def is_lockstep(clock: Input, timeout_s: float = LOCKSTEP_HEARTBEAT_TIMEOUT_S) -> bool:
    """Whether the sim's latest Clock (an ``Input`` of topic clock, polled) says lockstep and is at most
    ``timeout_s`` old. In lockstep the sim repeats its tick's Clock every 0.1 s while it waits, so only a sim that
    is gone (or starved for that long) lets it age; a realtime sim's Clock replaces it at once."""
    c = clock.latest
    return c is not None and c.mode == ClockMode.CLOCK_MODE_LOCKSTEP and clock.age_s() < timeout_s


class Node:
    """One service on the bus; see the module docstring. Always closed explicitly (or ``with``)."""

    def __init__(self, name: str, bus: BusConfig | None = None) -> None:
        self.name = name
        self.bus = bus if bus is not None else BusConfig.from_env()
        if self.bus.secure_dir is not None and self.bus.identity is None:
            self.bus = replace(self.bus, identity=name)  # the secure profile shows the certificate of this service
        self.robot = self.bus.robot
        self.host = os.environ.get("CNS_HOST", socket.gethostname())
        self.session = zenoh.open(self.bus.zenoh_config())
        self._token = self.session.liveliness().declare_token(liveliness_key(name, self.robot))
        self._waker = _Waker(self.session)
        #: ``Header.source_id`` of every output of this Node: new at every start, so a restart is a new stream
        self.source_id = new_source_id()
        # batched: at 10 Hz against a 0.3-s timeout there is no latency to save, and each express put is a batch
        self._heartbeat = Output(
            self.session,
            topic_key("heartbeat", self.robot, service=name),
            Heartbeat,
            express=False,
            source_id=self.source_id,
        )
        self._inputs: list[Input] = []
        self._outputs: list[Output] = [self._heartbeat]
        self._fast: list[zenoh.Subscriber] = []  # answer_ready's callbacks
        self._watch: PeerWatch | None = None
        self.state: ServiceState = ServiceState.SERVICE_STATE_STARTING
        self.last_error = ""
        #: extra per-topic (received, dropped) counts for the heartbeat, for services whose inputs are
        #: not ``Input``s (the recorder's FIFOs)
        self.extra_counters: Callable[[], tuple[Mapping[str, int], Mapping[str, int]]] | None = None
        self._last_beat_s = -float("inf")
        self._closed = False

    # -- typed IO ---------------------------------------------------------------------------------
    def output(self, topic: str, express: bool = True, **params: str) -> Output:
        """Publisher of a topic of the table (its key and message class come from there).

        ``express=False`` lets Zenoh batch the topic: cheaper to send, a little later to arrive."""
        t = load_topics()[topic]
        key_expr = topic_key(topic, self.robot, **params)
        out = Output(self.session, key_expr, message_class(t.message), express, self.source_id)
        self._outputs.append(out)
        return out

    def input(self, topic: str, rules: Rules | None = None, **params: str) -> Input:
        """Latest-value input of a topic of the table, validated (the generic rules and ``rules``, the
        receiver's own) and counted."""
        t = load_topics()[topic]
        cls = message_class(t.message)
        inp = Input(self.session, topic_key(topic, self.robot, **params), cls, topic, self._waker, rules)
        self._inputs.append(inp)
        return inp

    def answer_ready(self, topic: str, output: Output) -> None:
        """The fast path of a hop (design brief §3): a message on ``topic`` stamped tick t makes this Node's Zenoh
        callback put ``output``'s reply prepared for t (``Output.prepare``), if there is one. The callback reads
        the tick from the header and hands Zenoh ready bytes: it never computes, blocks or takes a lock. The loop
        still receives the message through its ``Input`` and answers whatever was not prepared (``put_ready``
        tells it whether the callback was first). A payload that does not decode is left to the loop's Input,
        which drops and counts it."""
        cls = message_class(load_topics()[topic].message)

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                tick = cls.FromString(sample.payload.to_bytes()).header.sim_tick
            except (DecodeError, ValueError):
                return
            output.put_ready(tick)

        self._fast.append(self.session.declare_subscriber(topic_key(topic, self.robot), on_sample))

    def watch(self) -> PeerWatch:
        """The node's view of its peers (created on first use)."""
        if self._watch is None:
            self._watch = PeerWatch(self.session, self.robot)
        return self._watch

    # -- status -------------------------------------------------------------------------------------
    def set_state(self, state: ServiceState, error: str = "") -> None:
        self.state = state
        if error:
            self.last_error = error

    def heartbeat(self, sim_tick: int = 0, force: bool = False) -> bool:
        """Publish a heartbeat if one is due (10 Hz); returns whether one was sent."""
        t = time.monotonic()
        if not force and t - self._last_beat_s < HEARTBEAT_PERIOD_S:
            return False
        self._last_beat_s = t
        hb = Heartbeat(service=self.name, state=self.state, pid=os.getpid(), host=self.host)
        errors = [i.last_error for i in self._inputs if i.last_error]
        hb.last_error = self.last_error or (errors[-1] if errors else "")
        for i in self._inputs:
            hb.received[i.name] = i.received
            hb.dropped[i.name] = i.dropped
        if self.extra_counters is not None:
            received, dropped = self.extra_counters()
            for k, n in received.items():
                hb.received[k] += n
            for k, n in dropped.items():
                hb.dropped[k] += n
        self._heartbeat.put(hb, sim_tick)
        return True

    def counters(self) -> dict[str, tuple[int, int]]:
        """(received, dropped) per input name."""
        return {i.name: (i.received, i.dropped) for i in self._inputs}

    # -- lifetime -----------------------------------------------------------------------------------
    def close(self) -> None:
        """Undeclare everything and close the session (zenoh-python can hang at exit otherwise)."""
        if self._closed:
            return
        self._closed = True
        self._waker.close()
        for sub in self._fast:
            sub.undeclare()
        for x in self._inputs:
            x.close()
        for o in self._outputs:
            o.close()
        if self._watch is not None:
            self._watch.close()
        self._token.undeclare()
        self.session.close()

    def __enter__(self) -> Node:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def drain(inputs: Iterable[Input]) -> None:
    """Poll every input once (keeps counters current when a loop only needs ``latest``)."""
    for i in inputs:
        i.poll()
