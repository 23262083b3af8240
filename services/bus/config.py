"""Zenoh session settings with the safe defaults of design brief §3.

Peer mode, multicast scouting off, loopback only. Services find each other through one explicit
*hub* endpoint: the sim (the body, always there) listens on it, every other service connects to it
and listens on a loopback port of its own; Zenoh's gossip over those links then meshes the peers
directly, so the mesh survives the hub going away. Another machine is reached by naming its
endpoint (launch file ``hosts`` or the environment).

Environment (set by the launcher, or by hand):
- ``CNS_ROBOT``: robot name in the keys ``cns/<robot>/...`` (default ``phage``);
- ``CNS_ZENOH_HUB``: the hub endpoint (default ``tcp/127.0.0.1:7447``);
- ``CNS_ZENOH_LISTEN``: comma-separated listen endpoints of this process (default ``tcp/127.0.0.1:0``);
- ``CNS_ZENOH_CONNECT``: extra comma-separated endpoints to connect to;
- ``CNS_SECURE_DIR``: the secure profile (``services.bus.security``): mutual TLS on every link with the
  certificates of ``cns certs --out DIR``, and the access-control list of the topic table;
- ``CNS_HOST``: which host's certificates of that folder this process shows (default ``local``).
"""

from __future__ import annotations

import json
import os
import socket
from dataclasses import dataclass, field, replace

import zenoh

from services.bus.security import LOCAL_HOST, SecurityError, access_control, tls_config, tls_endpoint
from services.bus.security import Identity as SecureIdentity

DEFAULT_ROBOT = "phage"
DEFAULT_HUB = "tcp/127.0.0.1:7447"
DEFAULT_LISTEN = "tcp/127.0.0.1:0"
TX_QUEUE_BATCHES = 16
"""batches Zenoh queues per link for the data priority before DROP congestion control drops (its default 2; 16 is
its maximum: a larger value panics the link's pipeline, ``*num <= RBLEN``), and as many for ``EXPRESS_PRIORITY``"""
EXPRESS_PRIORITY = zenoh.Priority.DATA_HIGH
"""Zenoh priority of every express output (services.bus.node.Output): each express put is a batch of its own, so
on the data queue they crowded out the batched streams when a link stalled (the soak's recorder: up to 10 ticks of
the sim's batched proprioception and body state lost at once); on a queue of their own the batched streams share
16 batches of up to 64 KiB each, and the express ones keep 16 puts (80 ms of a 200 Hz stream). Heartbeats, and in
realtime the sim's clock and the cpg's targets, are batched for the same reason (docs/bus.md, Queues)"""


def _split(text: str | None) -> tuple[str, ...]:
    return tuple(e.strip() for e in (text or "").split(",") if e.strip())


def free_loopback_endpoint() -> str:
    """``tcp/127.0.0.1:<port>`` of a port free right now (a private hub or control endpoint for a bench or a soak)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{sock.getsockname()[1]}"


@dataclass(frozen=True)
class BusConfig:
    """Where a process sits on the bus."""

    robot: str = DEFAULT_ROBOT
    """robot name, the second chunk of every key"""
    hub: str = DEFAULT_HUB
    """endpoint every process can reach; the hub process listens on it, the others connect"""
    is_hub: bool = False
    """this process listens on ``hub`` (the sim by default)"""
    listen: tuple[str, ...] = (DEFAULT_LISTEN,)
    """this process's own listen endpoints"""
    connect: tuple[str, ...] = field(default_factory=tuple)
    """extra endpoints to connect to (other machines)"""
    open_wait_ms: int | None = None
    """how long opening the session waits for its connect endpoints [ms] (Zenoh's ``scouting/delay``);
    None: Zenoh's default (500 ms). The links still form when the endpoints come up later."""
    secure_dir: str | None = None
    """folder of ``cns certs``: every link over mutual TLS, the topic table's access-control list; None: plain tcp"""
    secure_host: str = LOCAL_HOST
    """host whose certificates of ``secure_dir`` this process shows"""
    identity: str | None = None
    """service whose certificate this process shows (``Node`` sets its name); needed with ``secure_dir``"""

    @classmethod
    def from_env(cls, is_hub: bool = False) -> BusConfig:
        env = os.environ
        return cls(
            robot=env.get("CNS_ROBOT", DEFAULT_ROBOT),
            hub=env.get("CNS_ZENOH_HUB", DEFAULT_HUB),
            is_hub=is_hub,
            listen=_split(env.get("CNS_ZENOH_LISTEN")) or (DEFAULT_LISTEN,),
            connect=_split(env.get("CNS_ZENOH_CONNECT")),
            secure_dir=env.get("CNS_SECURE_DIR") or None,
            secure_host=env.get("CNS_HOST") or LOCAL_HOST,
        )

    def with_hub(self, is_hub: bool) -> BusConfig:
        return replace(self, is_hub=is_hub)

    def zenoh_config(self) -> zenoh.Config:
        if self.is_hub:
            listen, connect = (self.hub, *self.listen), self.connect
        else:
            listen, connect = self.listen, (self.hub, *self.connect)
        listen = tuple(dict.fromkeys(listen))  # de-duplicated, order kept
        connect = tuple(e for e in dict.fromkeys(connect) if e not in listen)
        c = zenoh.Config()
        if self.secure_dir is not None:
            if self.identity is None:
                raise SecurityError("secure profile: this process has no identity (its certificate's service name)")
            ident = SecureIdentity.find(self.secure_dir, self.secure_host, self.identity)
            listen, connect = tuple(map(tls_endpoint, listen)), tuple(map(tls_endpoint, connect))
            c.insert_json5("transport/link/tls", json.dumps(tls_config(ident)))
            c.insert_json5("access_control", json.dumps(access_control(self.robot)))
        c.insert_json5("mode", json.dumps("peer"))
        c.insert_json5("listen/endpoints", json.dumps(list(listen)))
        c.insert_json5("connect/endpoints", json.dumps(list(connect)))
        # Every express put is a batch of its own, and Zenoh queues 2 batches per link and priority by default: a
        # receiver descheduled for a few ms (a busy 2-core machine) made the sim drop messages toward it after the
        # 1-ms wait of DROP congestion control (cns soak: 82 of 123 601 lost at the recorder's link, idle machine).
        # 16 batches hold about 25 ms of the sim's ticks; the memory is allocated lazily, only under congestion.
        c.insert_json5("transport/link/tx/queue/size/data", json.dumps(TX_QUEUE_BATCHES))
        c.insert_json5("transport/link/tx/queue/size/data_high", json.dumps(TX_QUEUE_BATCHES))
        c.insert_json5("scouting/multicast/enabled", "false")
        c.insert_json5("scouting/gossip/enabled", "true")
        if self.open_wait_ms is not None:
            c.insert_json5("scouting/delay", json.dumps(self.open_wait_ms))
        return c
